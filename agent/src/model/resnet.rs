//! The torchvision-style ResNet backbone of the original code, at 88×200.

use serde::{Deserialize, Serialize};
use tch::nn::{self, ModuleT};
use tch::{Kind, Tensor};

/// ResNet depth: the number of basic blocks per stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Depth {
    /// Stages of 2, 2, 2, 2 blocks.
    ResNet18,
    /// Stages of 3, 4, 6, 3 blocks (the paper's).
    ResNet34,
}

impl Depth {
    fn blocks(self) -> [usize; 4] {
        match self {
            Depth::ResNet18 => [2, 2, 2, 2],
            Depth::ResNet34 => [3, 4, 6, 3],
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
fn bn(p: nn::Path, c: i64) -> nn::BatchNorm {
    let cfg = nn::BatchNormConfig {
        ws_init: nn::Init::Const(1.0),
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

/// A basic block's convolutions with their batch norms folded in.
#[derive(Debug)]
struct FoldedBlock {
    conv1: Folded,
    conv2: Folded,
    down: Option<Folded>,
}

impl FoldedBlock {
    fn forward(&self, xs: &Tensor) -> Tensor {
        let y = self.conv1.forward(xs).relu();
        let y = self.conv2.forward(&y);
        let skip = match &self.down {
            Some(d) => d.forward(xs),
            None => xs.shallow_clone(),
        };
        (y + skip).relu_()
    }
}

#[derive(Debug)]
struct BasicBlock {
    conv1: nn::Conv2D,
    bn1: nn::BatchNorm,
    conv2: nn::Conv2D,
    bn2: nn::BatchNorm,
    down: Option<(nn::Conv2D, nn::BatchNorm)>,
    stride: i64,
}

impl BasicBlock {
    fn new(p: nn::Path, cin: i64, cout: i64, stride: i64) -> Self {
        let down = (stride != 1 || cin != cout).then(|| {
            (
                conv(&p / "downsample" / "0", cin, cout, 1, stride, 0),
                bn(&p / "downsample" / "1", cout),
            )
        });
        Self {
            conv1: conv(&p / "conv1", cin, cout, 3, stride, 1),
            bn1: bn(&p / "bn1", cout),
            conv2: conv(&p / "conv2", cout, cout, 3, 1, 1),
            bn2: bn(&p / "bn2", cout),
            down,
            stride,
        }
    }

    fn folded(&self, kind: Kind) -> FoldedBlock {
        FoldedBlock {
            conv1: Folded::new(&self.conv1, &self.bn1, self.stride, 1, kind),
            conv2: Folded::new(&self.conv2, &self.bn2, 1, 1, kind),
            down: self
                .down
                .as_ref()
                .map(|(c, b)| Folded::new(c, b, self.stride, 0, kind)),
        }
    }

    fn forward_t(&self, xs: &Tensor, train: bool) -> Tensor {
        let y = xs.apply(&self.conv1).apply_t(&self.bn1, train).relu();
        let y = y.apply(&self.conv2).apply_t(&self.bn2, train);
        let skip = match &self.down {
            Some((c, b)) => xs.apply(c).apply_t(b, train),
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
    layers: Vec<Vec<BasicBlock>>,
    fc: nn::Linear,
    /// The driving form, once [`ResNet::fold`] made it.
    folded: Option<(Folded, Vec<FoldedBlock>)>,
}

impl ResNet {
    /// The number of features the stem-to-layer4 stack flattens to at
    /// 88×200: layer4 is C×3×7, and the original's `AvgPool2d(2)` leaves
    /// C×1×3.
    pub fn flat_features(backbone: &Backbone) -> i64 {
        backbone.base_channels() * 8 * 3
    }

    /// A freshly initialised network.
    pub fn new(p: nn::Path, backbone: &Backbone, in_channels: i64, out: i64) -> Self {
        let base = backbone.base_channels();
        let mut layers = Vec::new();
        let mut cin = base;
        for (i, &n) in backbone.depth.blocks().iter().enumerate() {
            let cout = base << i;
            let stride = if i == 0 { 1 } else { 2 };
            let lp = &p / format!("layer{}", i + 1);
            let blocks = (0..n)
                .map(|b| {
                    let s = if b == 0 { stride } else { 1 };
                    let blk = BasicBlock::new(&lp / b, cin, cout, s);
                    cin = cout;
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
