//! The side-task decoders of the paper's multi-task (and feature-mimic)
//! baselines (supplementary Tables "segmentation mask decoder" and
//! "intentions decoder"): from the perception embedding back to a 6-class
//! segmentation of the 88×200 frame, with skip connections from the
//! encoder's blocks, and from the intentions embedding to the three stop
//! intentions.

use tch::nn;
use tch::{Kind, Tensor};

use super::CLASSES;
use super::head::{EMBED, PERCEPTION};
use super::resnet::{Backbone, bn, linear};

/// A transposed convolution (no bias) whose output padding is chosen at
/// each call so that its output has the size of the encoder map it meets
/// (88×200 halves to odd sizes, which a fixed padding cannot invert).
#[derive(Debug)]
struct Deconv {
    ws: Tensor,
    k: i64,
    padding: i64,
}

impl Deconv {
    fn new(p: nn::Path, cin: i64, cout: i64, k: i64) -> Self {
        let n = (k * k * cout) as f64;
        let ws = p.var(
            "weight",
            &[cin, cout, k, k],
            nn::Init::Randn {
                mean: 0.0,
                stdev: (2.0 / n).sqrt(),
            },
        );
        Self {
            ws,
            k,
            padding: if k == 3 { 1 } else { 0 },
        }
    }

    /// Stride 2, up to `size` (H, W).
    fn forward(&self, xs: &Tensor, size: (i64, i64)) -> Tensor {
        let s = xs.size();
        let base = |n: i64| (n - 1) * 2 - 2 * self.padding + self.k;
        let op = |n: i64, want: i64| (want - base(n)).clamp(0, 1);
        let (oh, ow) = (op(s[2], size.0), op(s[3], size.1));
        xs.conv_transpose2d(
            &self.ws.to_kind(xs.kind()),
            None::<Tensor>,
            [2, 2],
            [self.padding, self.padding],
            [oh, ow],
            1,
            [1, 1],
        )
    }
}

fn conv3(p: nn::Path, cin: i64, cout: i64) -> nn::Conv2D {
    let cfg = nn::ConvConfig {
        padding: 1,
        bias: false,
        ..Default::default()
    };
    nn::conv2d(p, cin, cout, 3, cfg)
}

/// Deconv, BN, ReLU, then Conv 3×3, BN, ReLU: one up-sampling step.
#[derive(Debug)]
struct UpBlock {
    deconv: Deconv,
    bn1: nn::BatchNorm,
    conv: nn::Conv2D,
    bn2: nn::BatchNorm,
}

impl UpBlock {
    fn new(p: nn::Path, cin: i64, cout: i64, k: i64) -> Self {
        Self {
            deconv: Deconv::new(&p / "deconv", cin, cout, k),
            bn1: bn(&p / "bn1", cout),
            conv: conv3(&p / "conv", cout, cout),
            bn2: bn(&p / "bn2", cout),
        }
    }

    fn forward_t(&self, xs: &Tensor, size: (i64, i64), train: bool) -> Tensor {
        let y = self
            .deconv
            .forward(xs, size)
            .apply_t(&self.bn1, train)
            .relu();
        y.apply(&self.conv).apply_t(&self.bn2, train).relu()
    }
}

/// The segmentation decoder: FC 512 → C×1×3, then six up-sampling blocks
/// to the frame's size, each of the first five added to the encoder map of
/// its size (layer4, layer3, layer2, layer1, the stem), and a 3×3 conv to
/// the 6 class logits. C and the stage widths scale with the backbone
/// (512-256-128-64 at full width, as the paper's table).
#[derive(Debug)]
pub struct SegDecoder {
    fc: nn::Linear,
    blocks: Vec<UpBlock>,
    out: nn::Conv2D,
    top: i64,
}

impl SegDecoder {
    /// A decoder for an encoder of `backbone`'s (basic-block) shape.
    pub fn new(p: nn::Path, backbone: &Backbone) -> Self {
        let base = backbone.base_channels();
        let top = base * 8;
        // (in, out, kernel) per block: to layer4, 3, 2, 1, the stem, the frame.
        let widths = [
            (top, top, 2),
            (top, base * 4, 3),
            (base * 4, base * 2, 3),
            (base * 2, base, 3),
            (base, base, 3),
            (base, base, 3),
        ];
        let blocks = widths
            .iter()
            .enumerate()
            .map(|(k, &(i, o, kk))| UpBlock::new(&p / format!("up{k}"), i, o, kk))
            .collect();
        let cfg = nn::ConvConfig {
            padding: 1,
            bias: false,
            ..Default::default()
        };
        Self {
            fc: linear(&p / "fc", PERCEPTION, top * 3),
            blocks,
            out: nn::conv2d(&p / "out", base, CLASSES, 3, cfg),
            top,
        }
    }

    /// (N, 512) embedding and the encoder's maps [stem, layer1..4] →
    /// (N, 6, H, W) logits at `frame`'s size.
    pub fn forward_t(
        &self,
        p: &Tensor,
        skips: &[Tensor],
        frame: (i64, i64),
        train: bool,
    ) -> Tensor {
        let n = p.size()[0];
        let mut x = p.apply(&self.fc).view([n, self.top, 1, 3]);
        // Skips from the deepest: layer4, layer3, layer2, layer1, stem.
        let order = [4usize, 3, 2, 1, 0];
        for (k, block) in self.blocks.iter().enumerate() {
            let skip = order.get(k).and_then(|&i| skips.get(i));
            let size = match skip {
                Some(s) => (s.size()[2], s.size()[3]),
                None => frame,
            };
            x = block.forward_t(&x, size, train);
            if let Some(s) = skip {
                // Not `+=`: that would add in place into the ReLU output autograd keeps.
                x = &x + s;
            }
        }
        x.apply(&self.out)
    }
}

/// The intentions decoder: FC 128 → 256 → 256 → 3 (ReLU between), the
/// shape of the network's control branches.
#[derive(Debug)]
pub struct IntentionDecoder {
    l1: nn::Linear,
    l2: nn::Linear,
    l3: nn::Linear,
}

impl IntentionDecoder {
    /// Its three layers under `p`.
    pub fn new(p: nn::Path) -> Self {
        Self {
            l1: linear(&p / "0", EMBED, 256),
            l2: linear(&p / "1", 256, 256),
            l3: linear(&p / "2", 256, 3),
        }
    }

    /// (N, 128) → (N, 3) estimated intentions (linear, as the targets in
    /// [0, 1] are regressed with an L1 loss).
    pub fn forward(&self, i: &Tensor) -> Tensor {
        i.apply(&self.l1)
            .relu()
            .apply(&self.l2)
            .relu()
            .apply(&self.l3)
    }
}

/// What the multi-task network's decoders estimate.
#[derive(Debug)]
pub struct SideOutputs {
    /// (N, 6, H, W) segmentation logits.
    pub seg: Tensor,
    /// (N, 3) estimated stop intentions.
    pub intentions: Tensor,
}

impl SideOutputs {
    /// The most likely class of each pixel, (N, H, W) u8.
    pub fn labels(&self) -> Tensor {
        self.seg.argmax(1, false).to_kind(Kind::Uint8)
    }
}

/// Both decoders.
#[derive(Debug)]
pub struct Decoders {
    /// Segmentation.
    pub seg: SegDecoder,
    /// Intentions.
    pub intentions: IntentionDecoder,
}

impl Decoders {
    /// Under `p / "seg_decoder"` and `p / "intention_decoder"`.
    pub fn new(p: &nn::Path, backbone: &Backbone) -> Self {
        Self {
            seg: SegDecoder::new(p / "seg_decoder", backbone),
            intentions: IntentionDecoder::new(p / "intention_decoder"),
        }
    }
}
