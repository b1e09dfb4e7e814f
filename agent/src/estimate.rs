//! The two-stage methods' input: a perception network's estimates of the
//! segmentation and the stop intentions, from RGB, in place of the true
//! ones — what two-stage drives from, what two-stage-F fine-tunes the
//! squeeze network on, and, coarsened to boxes, what efficient seg learns
//! from (the paper's LEVA-like baseline).

use std::collections::VecDeque;

use tch::{Device, Kind, Tensor};

use crate::model::{Input, Model};

/// The classes efficient seg coarsens to bounding boxes: pedestrian,
/// vehicle, traffic sign (LEVA coarsens the same kinds of object).
pub const COARSE_CLASSES: [u8; 3] = [1, 4, 5];

/// A trained perception network, estimating.
#[derive(Debug)]
pub struct Estimator {
    model: Model,
    coarse: bool,
}

impl Estimator {
    /// A perception model (`crate::train::RunDir::load_estimator` loads a
    /// run's), coarsening its segmentation when `coarse`.
    pub fn from_model(model: Model, coarse: bool) -> Self {
        Self { model, coarse }
    }

    /// Replaces `input`'s segmentation and intentions by the estimates
    /// from its RGB: the most likely class per pixel (boxes for the coarse
    /// classes when coarsening) and the intentions clamped to [0, 1].
    ///
    /// # Panics
    /// When `input` has no RGB.
    pub fn replace(&self, input: &mut Input) {
        // The perception network reads the RGB (and speed) alone.
        let side = tch::no_grad(|| self.model.net.estimate(input))
            .side
            .expect("a perception network estimates the side tasks");
        let labels = side.labels();
        input.seg = Some(if self.coarse {
            coarsen(&labels)
        } else {
            labels
        });
        input.intentions = Some(side.intentions.clamp(0.0, 1.0).detach());
    }
}

/// Labels (N, H, W) with every 4-connected region of a coarse class
/// replaced by its bounding box (boxes drawn in class order, so a later
/// class covers an earlier one where boxes overlap); the other classes
/// stay as they are outside the boxes.
pub fn coarsen(labels: &Tensor) -> Tensor {
    let device = labels.device();
    let size = labels.size();
    let (n, h, w) = (size[0], size[1] as usize, size[2] as usize);
    let flat: Vec<u8> = Vec::try_from(
        labels
            .to_kind(Kind::Uint8)
            .to_device(Device::Cpu)
            .contiguous()
            .view([-1]),
    )
    .expect("u8 labels");
    let mut out = flat.clone();
    for f in 0..n as usize {
        let frame = &flat[f * h * w..(f + 1) * h * w];
        let dst = &mut out[f * h * w..(f + 1) * h * w];
        for &class in &COARSE_CLASSES {
            for (x0, y0, x1, y1) in boxes(frame, h, w, class) {
                for y in y0..=y1 {
                    dst[y * w + x0..=y * w + x1].fill(class);
                }
            }
        }
    }
    Tensor::from_slice(&out)
        .view([n, h as i64, w as i64])
        .to_device(device)
}

/// The bounding boxes (x0, y0, x1, y1, inclusive) of the 4-connected
/// regions of `class` in one H×W frame.
pub fn boxes(frame: &[u8], h: usize, w: usize, class: u8) -> Vec<(usize, usize, usize, usize)> {
    let mut seen = vec![false; h * w];
    let mut found = Vec::new();
    let mut queue = VecDeque::new();
    for start in 0..h * w {
        if seen[start] || frame[start] != class {
            continue;
        }
        seen[start] = true;
        queue.push_back(start);
        let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
        while let Some(i) = queue.pop_front() {
            let (x, y) = (i % w, i / w);
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            let mut visit = |j: usize| {
                if !seen[j] && frame[j] == class {
                    seen[j] = true;
                    queue.push_back(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < w {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - w);
            }
            if y + 1 < h {
                visit(i + w);
            }
        }
        found.push((x0, y0, x1, y1));
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_become_their_boxes_and_other_classes_stay() {
        // 4×5: an L-shaped vehicle (4) and a lone pedestrian pixel (1) on
        // road (3).
        #[rustfmt::skip]
        let frame: Vec<u8> = vec![
            3, 4, 3, 3, 3,
            3, 4, 4, 4, 3,
            3, 3, 3, 3, 1,
            2, 2, 2, 2, 2,
        ];
        assert_eq!(boxes(&frame, 4, 5, 4), vec![(1, 0, 3, 1)]);
        assert_eq!(boxes(&frame, 4, 5, 1), vec![(4, 2, 4, 2)]);
        let t = Tensor::from_slice(&frame).view([1, 4, 5]);
        let got: Vec<u8> = Vec::try_from(coarsen(&t).view([-1])).unwrap();
        #[rustfmt::skip]
        let want: Vec<u8> = vec![
            3, 4, 4, 4, 3,
            3, 4, 4, 4, 3,
            3, 3, 3, 3, 1,
            2, 2, 2, 2, 2,
        ];
        assert_eq!(got, want);
    }

    #[test]
    fn two_regions_give_two_boxes() {
        let frame: Vec<u8> = vec![5, 0, 5, 0, 0, 0];
        assert_eq!(boxes(&frame, 2, 3, 5), vec![(0, 0, 0, 0), (2, 0, 2, 0)]);
    }
}
