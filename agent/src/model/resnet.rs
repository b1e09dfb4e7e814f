//! The torchvision-style ResNet backbone of the original code, at 88×200.

use serde::{Deserialize, Serialize};
use tch::nn::{self, ModuleT};
use tch::{Kind, Tensor};

/// ResNet depth: the number of blocks per stage, and their kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Depth {
    /// Stages of 2, 2, 2, 2 basic blocks.
    ResNet18,
    /// Stages of 3, 4, 6, 3 basic blocks (the paper's).
    ResNet34,
    /// Stages of 3, 4, 6, 3 bottleneck blocks (the CPU profile's Res-NM:
    /// at a quarter width about the parameters of two quarter-width
    /// ResNet18s, as ResNet101 is of two ResNet34s).
    ResNet50,
    /// Stages of 3, 4, 23, 3 bottleneck blocks (the paper's Res101-NM).
    ResNet101,
}

impl Depth {
    fn blocks(self) -> [usize; 4] {
        match self {
            Depth::ResNet18 => [2, 2, 2, 2],
            Depth::ResNet34 | Depth::ResNet50 => [3, 4, 6, 3],
            Depth::ResNet101 => [3, 4, 23, 3],
        }
    }

    /// Output channels of a block per channel of its stage's width: 1 for
    /// basic blocks, 4 for bottlenecks (torchvision's `expansion`).
    pub fn expansion(self) -> i64 {
        match self {
            Depth::ResNet18 | Depth::ResNet34 => 1,
            Depth::ResNet50 | Depth::ResNet101 => 4,
        }
    }
}

/// The shape of one backbone.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Backbone {
    /// Blocks per stage.
    pub depth: Depth,
    /// Channel multiplier: 1.0 is torchvision's 64-128-256-512; CPU-sized
    /// variants use less (0.25 gives 16-32-64-128). Stage widths are rounded
    /// to a multiple of 8 so vectorised kernels stay efficient.
    pub width: f64,
    /// Start every residual block as the identity: the batch norm after a
    /// block's last convolution initialised with weight 0 instead of 1
    /// (torchvision's `zero_init_residual`, Goyal et al. 2017). Not the
    /// original's init: ours for the deep bottleneck Res-NM trained from
    /// scratch, which with the original's init does not learn to turn
    /// (README, "Res-NM"). Absent in older configs, which keep theirs.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub zero_residual: bool,
}

impl Backbone {
    /// Channels of the first stage.
    pub fn base_channels(&self) -> i64 {
        (((64.0 * self.width) / 8.0).round() as i64).max(1) * 8
    }
}

/// Conv init of the original (`normal(0, sqrt(2/n))`, n = k·k·out).
fn conv(p: nn::Path, cin: i64, cout: i64, k: i64, stride: i64, pad: i64) -> nn::Conv2D {
    let n = (k * k * cout) as f64;
    let cfg = nn::ConvConfig {
        stride,
        padding: pad,
        bias: false,
        ws_init: nn::Init::Randn {
            mean: 0.0,
            stdev: (2.0 / n).sqrt(),
        },
        ..Default::default()
    };
    nn::conv2d(p, cin, cout, k, cfg)
}

/// BN with weight 1 and bias 0, as torchvision initialises it.
pub(crate) fn bn(p: nn::Path, c: i64) -> nn::BatchNorm {
    bn_with(p, c, 1.0)
}

/// BN with weight `gamma` and bias 0.
fn bn_with(p: nn::Path, c: i64, gamma: f64) -> nn::BatchNorm {
    let cfg = nn::BatchNormConfig {
        ws_init: nn::Init::Const(gamma),
        bs_init: nn::Init::Const(0.0),
        ..Default::default()
    };
    nn::batch_norm2d(p, c, cfg)
}

/// Xavier-uniform weights and bias 0.1: the init the original gives every
/// `nn.Linear`, the ResNet's fc included.
pub fn linear(p: nn::Path, cin: i64, cout: i64) -> nn::Linear {
    let bound = (6.0 / (cin + cout) as f64).sqrt();
    let cfg = nn::LinearConfig {
        ws_init: nn::Init::Uniform {
            lo: -bound,
            up: bound,
        },
        bs_init: Some(nn::Init::Const(0.1)),
        bias: true,
    };
    nn::linear(p, cin, cout, cfg)
}

/// A convolution with the batch norm after it folded in (inference only):
/// `bn(conv(x)) = conv'(x) + b'` with the running statistics, one call
/// instead of two.
#[derive(Debug)]
struct Folded {
    ws: Tensor,
    bs: Tensor,
    stride: i64,
    padding: i64,
}

/// libtorch's batch-norm epsilon, which `bn` keeps.
const BN_EPS: f64 = 1e-5;

impl Folded {
    /// Computed in fp32 whatever the layers hold, stored as `kind`.
    fn new(conv: &nn::Conv2D, bn: &nn::BatchNorm, stride: i64, padding: i64, kind: Kind) -> Self {
        tch::no_grad(|| {
            let f = |t: &Tensor| t.to_kind(Kind::Float);
            let gamma = f(bn.ws.as_ref().expect("batch norm has a weight"));
            let beta = f(bn.bs.as_ref().expect("batch norm has a bias"));
            let scale = gamma / (f(&bn.running_var) + BN_EPS).sqrt();
            // Channels last, the layout the camera's frames arrive in.
            let ws = (f(&conv.ws) * scale.view([-1, 1, 1, 1]))
                .to_kind(kind)
                .permute([0, 2, 3, 1])
                .contiguous()
                .permute([0, 3, 1, 2]);
            Self {
                ws,
                bs: (beta - f(&bn.running_mean) * scale).to_kind(kind),
                stride,
                padding,
            }
        })
    }

    fn forward(&self, xs: &Tensor) -> Tensor {
        xs.conv2d(
            &self.ws,
            Some(&self.bs),
            [self.stride, self.stride],
            [self.padding, self.padding],
            [1, 1],
            1,
        )
    }
}

/// A block's convolutions with their batch norms folded in.
#[derive(Debug)]
struct FoldedBlock {
    convs: Vec<Folded>,
    down: Option<Folded>,
}

impl FoldedBlock {
    fn forward(&self, xs: &Tensor) -> Tensor {
        let last = self.convs.len() - 1;
        let mut y = xs.shallow_clone();
        for (k, c) in self.convs.iter().enumerate() {
            y = c.forward(&y);
            if k < last {
                y = y.relu();
            }
        }
        let skip = match &self.down {
            Some(d) => d.forward(xs),
            None => xs.shallow_clone(),
        };
        (y + skip).relu_()
    }
}

/// One convolution and the batch norm after it, with the conv's stride
/// and padding.
#[derive(Debug)]
struct ConvBn {
    conv: nn::Conv2D,
    bn: nn::BatchNorm,
    stride: i64,
    padding: i64,
}

impl ConvBn {
    /// `conv{k}` / `bn{k}` under `p`, torchvision's names; the batch norm's
    /// weight starts at `gamma`.
    fn new(p: &nn::Path, k: usize, shape: [i64; 4], gamma: f64) -> Self {
        let [cin, cout, size, stride] = shape;
        let padding = size / 2;
        Self {
            conv: conv(p / format!("conv{k}"), cin, cout, size, stride, padding),
            bn: bn_with(p / format!("bn{k}"), cout, gamma),
            stride,
            padding,
        }
    }

    fn folded(&self, kind: Kind) -> Folded {
        Folded::new(&self.conv, &self.bn, self.stride, self.padding, kind)
    }

    fn forward_t(&self, xs: &Tensor, train: bool) -> Tensor {
        xs.apply(&self.conv).apply_t(&self.bn, train)
    }
}

/// A residual block: torchvision's basic block (3×3, 3×3) or bottleneck
/// (1×1, 3×3 with the stride, 1×1 to 4× the width), with ReLUs between
/// its convolutions and after the skip sum.
#[derive(Debug)]
struct Block {
    convs: Vec<ConvBn>,
    down: Option<ConvBn>,
}

impl Block {
    /// A block of `depth`'s kind from `cin` channels to a stage of width
    /// `width` (`width × expansion` out); with `zero_residual` its last
    /// batch norm starts at weight 0, so the block starts as the identity.
    fn new(
        p: nn::Path,
        depth: Depth,
        cin: i64,
        width: i64,
        stride: i64,
        zero_residual: bool,
    ) -> Self {
        let cout = width * depth.expansion();
        // The shortcut first: variables are drawn from the seeded
        // generator in creation order, and this is the order runs were
        // initialised in before bottlenecks existed.
        let down = (stride != 1 || cin != cout).then(|| ConvBn {
            conv: conv(&p / "downsample" / "0", cin, cout, 1, stride, 0),
            bn: bn(&p / "downsample" / "1", cout),
            stride,
            padding: 0,
        });
        let last = if zero_residual { 0.0 } else { 1.0 };
        let convs = if depth.expansion() == 1 {
            vec![
                ConvBn::new(&p, 1, [cin, width, 3, stride], 1.0),
                ConvBn::new(&p, 2, [width, width, 3, 1], last),
            ]
        } else {
            vec![
                ConvBn::new(&p, 1, [cin, width, 1, 1], 1.0),
                ConvBn::new(&p, 2, [width, width, 3, stride], 1.0),
                ConvBn::new(&p, 3, [width, cout, 1, 1], last),
            ]
        };
        Self { convs, down }
    }

    fn folded(&self, kind: Kind) -> FoldedBlock {
        FoldedBlock {
            convs: self.convs.iter().map(|c| c.folded(kind)).collect(),
            down: self.down.as_ref().map(|d| d.folded(kind)),
        }
    }

    fn forward_t(&self, xs: &Tensor, train: bool) -> Tensor {
        let last = self.convs.len() - 1;
        let mut y = xs.shallow_clone();
        for (k, c) in self.convs.iter().enumerate() {
            y = c.forward_t(&y, train);
            if k < last {
                y = y.relu();
            }
        }
        let skip = match &self.down {
            Some(d) => d.forward_t(xs, train),
            None => xs.shallow_clone(),
        };
        (y + skip).relu()
    }
}

/// A ResNet from an image with `in_channels` channels to a linear
/// `out`-vector.
///
/// The variable names follow torchvision's (`conv1`, `layer1.0.bn1`, …,
/// `fc`), so ImageNet weights converted from a torchvision checkpoint load
/// by name.
#[derive(Debug)]
pub struct ResNet {
    conv1: nn::Conv2D,
    bn1: nn::BatchNorm,
    layers: Vec<Vec<Block>>,
    fc: nn::Linear,
    /// The driving form, once [`ResNet::fold`] made it.
    folded: Option<(Folded, Vec<FoldedBlock>)>,
}

impl ResNet {
    /// The number of features the stem-to-layer4 stack flattens to at
    /// 88×200: layer4 is C×3×7, and the original's `AvgPool2d(2)` leaves
    /// C×1×3.
    pub fn flat_features(backbone: &Backbone) -> i64 {
        backbone.base_channels() * 8 * backbone.depth.expansion() * 3
    }

    /// A freshly initialised network.
    pub fn new(p: nn::Path, backbone: &Backbone, in_channels: i64, out: i64) -> Self {
        let base = backbone.base_channels();
        let mut layers = Vec::new();
        let mut cin = base;
        let depth = backbone.depth;
        for (i, &n) in depth.blocks().iter().enumerate() {
            let width = base << i;
            let stride = if i == 0 { 1 } else { 2 };
            let lp = &p / format!("layer{}", i + 1);
            let blocks = (0..n)
                .map(|b| {
                    let s = if b == 0 { stride } else { 1 };
                    let blk = Block::new(&lp / b, depth, cin, width, s, backbone.zero_residual);
                    cin = width * depth.expansion();
                    blk
                })
                .collect();
            layers.push(blocks);
        }
        Self {
            conv1: conv(&p / "conv1", in_channels, base, 7, 2, 3),
            bn1: bn(&p / "bn1", base),
            layers,
            fc: linear(&p / "fc", Self::flat_features(backbone), out),
            folded: None,
        }
    }

    /// Folds every batch norm into the convolution before it, for driving:
    /// from now on eval-mode passes run the folded convolutions (a third
    /// fewer libtorch calls, the same function up to rounding). Training
    /// passes are unaffected but a folded network must not be trained:
    /// the folded copy would not follow its weights. The folded
    /// convolutions are computed in fp32 and stored as `kind`.
    pub fn fold(&mut self, kind: Kind) {
        let stem = Folded::new(&self.conv1, &self.bn1, 2, 3, kind);
        let blocks = self
            .layers
            .iter()
            .flatten()
            .map(|b| b.folded(kind))
            .collect();
        self.folded = Some((stem, blocks));
    }

    /// Image (N, C, 88, 200) → (N, out), linear.
    pub fn forward_t(&self, xs: &Tensor, train: bool) -> Tensor {
        if let (Some((stem, blocks)), false) = (&self.folded, train) {
            let mut x = stem
                .forward(xs)
                .relu()
                .max_pool2d([3, 3], [2, 2], [1, 1], [1, 1], false);
            for b in blocks {
                x = b.forward(&x);
            }
            return self.pool_fc(&x);
        }
        self.forward_layers(xs, train, None).0
    }

    /// Eval-mode pass through the unfolded weights that also returns the
    /// output of `layer` (1–4): the feature maps Grad-CAM weighs
    /// (`crate::saliency`), still in the graph so gradients reach them.
    /// `None` when there is no such layer.
    pub fn forward_capture(&self, xs: &Tensor, layer: usize) -> (Tensor, Option<Tensor>) {
        self.forward_layers(xs, false, Some(layer))
    }

    /// The unfolded pass that also returns the stem's output (after its
    /// ReLU, before the max-pool) and each layer's, in that order: the
    /// skip connections of the multi-task segmentation decoder.
    pub fn forward_skips(&self, xs: &Tensor, train: bool) -> (Tensor, Vec<Tensor>) {
        let stem = xs.apply(&self.conv1).apply_t(&self.bn1, train).relu();
        let mut x = stem.max_pool2d([3, 3], [2, 2], [1, 1], [1, 1], false);
        let mut maps = vec![stem];
        for layer in &self.layers {
            for block in layer {
                x = block.forward_t(&x, train);
            }
            maps.push(x.shallow_clone());
        }
        (self.pool_fc(&x), maps)
    }

    /// The unfolded pass, keeping layer `capture`'s output when asked.
    fn forward_layers(
        &self,
        xs: &Tensor,
        train: bool,
        capture: Option<usize>,
    ) -> (Tensor, Option<Tensor>) {
        let mut x = xs
            .apply(&self.conv1)
            .apply_t(&self.bn1, train)
            .relu()
            .max_pool2d([3, 3], [2, 2], [1, 1], [1, 1], false);
        let mut kept = None;
        for (k, layer) in self.layers.iter().enumerate() {
            for block in layer {
                x = block.forward_t(&x, train);
            }
            if capture == Some(k + 1) {
                kept = Some(x.shallow_clone());
            }
        }
        (self.pool_fc(&x), kept)
    }

    /// layer4's output → the linear output.
    fn pool_fc(&self, x: &Tensor) -> Tensor {
        x.avg_pool2d([2, 2], [2, 2], [0, 0], false, true, None::<i64>)
            .flatten(1, -1)
            .apply(&self.fc)
    }
}

impl ModuleT for ResNet {
    fn forward_t(&self, xs: &Tensor, train: bool) -> Tensor {
        ResNet::forward_t(self, xs, train)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::Device;

    /// A block of `depth` from 64 channels to 64, stride 1, on a
    /// non-negative input (what a ReLU hands the next block).
    fn block_output(depth: Depth, zero_residual: bool) -> (Tensor, Tensor) {
        tch::manual_seed(3);
        let vs = nn::VarStore::new(Device::Cpu);
        let width = 64 / depth.expansion();
        let block = Block::new(vs.root(), depth, 64, width, 1, zero_residual);
        let x = Tensor::randn([2, 64, 6, 7], (Kind::Float, Device::Cpu)).relu();
        let y = block.forward_t(&x, true);
        (x, y)
    }

    #[test]
    fn a_zero_residual_block_starts_as_the_identity() {
        for depth in [Depth::ResNet18, Depth::ResNet50] {
            let (x, y) = block_output(depth, true);
            assert!(y.allclose(&x, 1e-6, 1e-6, false), "{depth:?}");
            let (x, y) = block_output(depth, false);
            assert!(!y.allclose(&x, 1e-2, 1e-2, false), "{depth:?}");
        }
    }
}
