//! Where a network's go/stop decisions part from the expert's, open loop.
//!
//! A closed-loop failure such as "the car stands at a junction through the
//! green phases" has two readings — the network does not see the light, or
//! it has learnt that a standing car keeps standing (the inertia problem) —
//! and a validation loss averaged over all frames tells them apart no
//! better than it tells a good driver from a bad one. This probe sorts the
//! frames of a dataset by situation (standing or moving, and what the
//! expert's stop intentions say) and counts, in each, how often the network
//! would go where the expert goes, with the original's post-processing.
//! For a mimic network, it also measures how far its intentions embedding
//! is from the squeeze network's in each situation, in units of how much
//! the squeeze network's embedding varies over all frames (1: as far as a
//! constant at its mean would be on average).

use tch::{Device, Kind, Tensor};

use crate::Error;
use crate::data::loader::read_batch;
use crate::data::{Batch, Dataset, Needs};
use crate::model::{Arch, Model, Output};
use crate::policy::post_process;

/// A car slower than this (m/s) counts as standing.
pub const STANDING: f32 = 0.5;

/// The situations frames are sorted into, in table order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Situation {
    /// Standing, and the expert drives off after waiting at a light (the
    /// light has turned green).
    StartsAtLight,
    /// Standing, and the expert drives off otherwise (an episode's start,
    /// a vehicle or pedestrian gone).
    StartsOff,
    /// Standing, the expert waits, a light asks it to.
    WaitsAtLight,
    /// Standing, the expert waits for a vehicle or a pedestrian.
    WaitsForAgent,
    /// Standing, the expert waits and no intention asks it to.
    WaitsOtherwise,
    /// Moving, a light asks to slow down or stop.
    MovingLight,
    /// Moving, a vehicle or pedestrian asks to slow down or stop.
    MovingAgent,
    /// Moving with nothing to stop for.
    MovingFree,
}

impl Situation {
    /// All, in table order.
    pub const ALL: [Situation; N] = [
        Situation::StartsAtLight,
        Situation::StartsOff,
        Situation::WaitsAtLight,
        Situation::WaitsForAgent,
        Situation::WaitsOtherwise,
        Situation::MovingLight,
        Situation::MovingAgent,
        Situation::MovingFree,
    ];

    /// A row label.
    pub fn label(self) -> &'static str {
        match self {
            Situation::StartsAtLight => "standing, expert drives off: light turned green",
            Situation::StartsOff => "standing, expert drives off: start, or the way cleared",
            Situation::WaitsAtLight => "standing, expert waits: light",
            Situation::WaitsForAgent => "standing, expert waits: vehicle/pedestrian",
            Situation::WaitsOtherwise => "standing, expert waits: no intention",
            Situation::MovingLight => "moving, light asks to stop",
            Situation::MovingAgent => "moving, vehicle/pedestrian asks to stop",
            Situation::MovingFree => "moving, nothing to stop for",
        }
    }

    /// The situation of a frame: its speed, intentions [light, vehicle,
    /// pedestrian] (1 = free), the expert's decision, and whether the car
    /// has stood at a light since it last moved.
    pub fn of(speed: f32, intentions: [f32; 3], expert_goes: bool, waited_at_light: bool) -> Self {
        let light = intentions[0] < 1.0;
        let agent = intentions[1] < 1.0 || intentions[2] < 1.0;
        match (speed < STANDING, expert_goes) {
            (true, true) if waited_at_light => Situation::StartsAtLight,
            (true, true) => Situation::StartsOff,
            (true, false) if light => Situation::WaitsAtLight,
            (true, false) if agent => Situation::WaitsForAgent,
            (true, false) => Situation::WaitsOtherwise,
            (false, _) if light => Situation::MovingLight,
            (false, _) if agent => Situation::MovingAgent,
            (false, _) => Situation::MovingFree,
        }
    }

    /// A short name for the command line (`agent saliency --situation`).
    pub fn name(self) -> &'static str {
        match self {
            Situation::StartsAtLight => "starts-at-light",
            Situation::StartsOff => "starts-off",
            Situation::WaitsAtLight => "waits-at-light",
            Situation::WaitsForAgent => "waits-for-agent",
            Situation::WaitsOtherwise => "waits-otherwise",
            Situation::MovingLight => "moving-light",
            Situation::MovingAgent => "moving-agent",
            Situation::MovingFree => "moving-free",
        }
    }

    /// The situation named `name` (see [`Situation::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Its row: [`Situation::ALL`] lists the variants in declaration order.
    fn index(self) -> usize {
        self as usize
    }
}

/// Situations.
pub const N: usize = 8;

/// "Goes": after the original's post-processing the throttle exceeds the
/// brake and is not negligible.
pub fn goes(throttle: f64, brake: f64) -> bool {
    let c = post_process(0.0, throttle, brake);
    c.throttle > 0.05 && c.throttle > c.brake
}

/// One network's counts in one situation.
#[derive(Debug, Clone, Copy, Default)]
pub struct Cell {
    /// Frames where the network goes.
    pub goes: u64,
    /// Frames where its decision equals the expert's.
    pub agrees: u64,
    /// Sum of |Δ| over steer, throttle, brake (mean of the three).
    pub control_error: f64,
    /// Sum over frames of ‖I − I*‖² (mimic networks beside a squeeze one).
    pub intention_error: f64,
}

/// The probe's result: per situation, the frames and the expert's go count,
/// and per network its cells.
#[derive(Debug, Clone)]
pub struct Report {
    /// Network names, in column order.
    pub names: Vec<String>,
    /// Frames per situation.
    pub frames: [u64; N],
    /// Expert go count per situation.
    pub expert_goes: [u64; N],
    /// `cells[net][situation]`.
    pub cells: Vec<[Cell; N]>,
    /// Per network, whether its intentions embedding is compared.
    pub compared: Vec<bool>,
    /// Mean over all frames of ‖I* − mean I*‖², the squeeze network's
    /// intentions embedding's spread (zero without a squeeze network): the
    /// unit of the intention errors.
    pub intention_spread: f64,
}

/// A network to probe.
#[derive(Debug, Clone, Copy)]
pub struct Probed<'a> {
    /// Its name in the table.
    pub name: &'a str,
    /// The network.
    pub model: &'a Model,
    /// Whether it was trained to mimic the squeeze network's embeddings
    /// (SAM, not SAM-NM): then its intentions embedding is compared.
    pub mimics: bool,
}

/// Runs every network over every frame of `ds`, in episode order, in
/// batches of `batch`. A squeeze network among `nets` is the reference the
/// mimicking networks' intentions embeddings are compared with.
pub fn probe(
    nets: &[Probed],
    ds: &Dataset,
    batch: usize,
    device: Device,
    progress: bool,
) -> Result<Report, Error> {
    let arch = |p: &Probed| p.model.net.config().arch;
    let needs = Needs {
        seg: nets.iter().any(|p| arch(p) == Arch::Squeeze),
        rgb: nets.iter().any(|p| arch(p).sees_rgb()),
    };
    let reference = nets.iter().position(|p| arch(p) == Arch::Squeeze);
    let bar = if progress {
        meter::Meter::new("probe", ds.len() as u64, "frames")
    } else {
        meter::Meter::hidden()
    };
    let mut report = Report {
        names: nets.iter().map(|p| p.name.to_string()).collect(),
        frames: [0; N],
        expert_goes: [0; N],
        cells: vec![[Cell::default(); N]; nets.len()],
        compared: nets
            .iter()
            .map(|p| p.mimics && reference.is_some())
            .collect(),
        intention_spread: 0.0,
    };
    let mut history = History::default();
    let (mut i_sum, mut i_sq): (Option<Tensor>, f64) = (None, 0.0);
    let mut readers = ds.readers()?;
    let all: Vec<usize> = (0..ds.len()).collect();
    for chunk in all.chunks(batch.max(1)) {
        let b = read_batch(ds, &mut readers, chunk, needs)?;
        let expert: Vec<bool> = (0..b.n)
            .map(|k| goes(b.controls[k * 3 + 1] as f64, b.controls[k * 3 + 2] as f64))
            .collect();
        let situations: Vec<Situation> = chunk
            .iter()
            .enumerate()
            .map(|(k, &g)| history.next(ds.frames[g].0, &b, k, expert[k]))
            .collect();
        for (s, &e) in situations.iter().zip(&expert) {
            report.frames[s.index()] += 1;
            report.expert_goes[s.index()] += e as u64;
        }
        let (input, _) = b.to_device(device);
        let outs: Vec<Output> = nets
            .iter()
            .map(|p| tch::no_grad(|| p.model.net.forward_t(&input, false)))
            .collect();
        let reference_i = reference.map(|r| outs[r].i.to_kind(Kind::Double));
        if let Some(i) = &reference_i {
            let s = i.sum_dim_intlist([0].as_slice(), false, Kind::Double);
            i_sum = Some(match i_sum.take() {
                Some(t) => t + s,
                None => s,
            });
            i_sq += i.square().sum(Kind::Double).double_value(&[]);
        }
        for (n, out) in outs.iter().enumerate() {
            let controls = out.controls(&b.branch);
            let ierr = match (&reference_i, report.compared[n]) {
                (Some(r), true) => Some(row_sq_error(&out.i, r)),
                _ => None,
            };
            for (k, s) in situations.iter().enumerate() {
                let cell = &mut report.cells[n][s.index()];
                let [st, th, br] = controls[k];
                let e = &b.controls[k * 3..k * 3 + 3];
                let net_goes = goes(th, br);
                cell.goes += net_goes as u64;
                cell.agrees += (net_goes == expert[k]) as u64;
                cell.control_error += ((st - e[0] as f64).abs()
                    + (th - e[1] as f64).abs()
                    + (br - e[2] as f64).abs())
                    / 3.0;
                if let Some(v) = &ierr {
                    cell.intention_error += v[k];
                }
            }
        }
        bar.inc(chunk.len() as u64);
    }
    bar.finish();
    if let Some(sum) = i_sum {
        let n = ds.len() as f64;
        let mean_sq = sum.square().sum(Kind::Double).double_value(&[]) / (n * n);
        report.intention_spread = i_sq / n - mean_sq;
    }
    Ok(report)
}

/// The situation of every frame of `ds`, in dataset order (as [`probe`]
/// sorts them; `crate::saliency` picks frames by it).
pub fn situations(ds: &Dataset, progress: bool) -> Result<Vec<Situation>, Error> {
    let bar = if progress {
        meter::Meter::new("situations", ds.len() as u64, "frames")
    } else {
        meter::Meter::hidden()
    };
    let needs = Needs {
        seg: false,
        rgb: false,
    };
    let mut history = History::default();
    let mut readers = ds.readers()?;
    let all: Vec<usize> = (0..ds.len()).collect();
    let mut out = Vec::with_capacity(ds.len());
    for chunk in all.chunks(256) {
        let b = read_batch(ds, &mut readers, chunk, needs)?;
        for (k, &g) in chunk.iter().enumerate() {
            let c = &b.controls[k * 3..k * 3 + 3];
            let expert = goes(c[1] as f64, c[2] as f64);
            out.push(history.next(ds.frames[g].0, &b, k, expert));
        }
        bar.inc(chunk.len() as u64);
    }
    bar.finish();
    Ok(out)
}

/// Whether the car has stood at a light since it last moved, frame by
/// frame in episode order.
#[derive(Debug, Default)]
struct History {
    file: Option<u32>,
    waited_at_light: bool,
}

impl History {
    /// The situation of frame `k` of `b`, from file `file`, where the
    /// expert goes or not.
    fn next(&mut self, file: u32, b: &Batch, k: usize, expert_goes: bool) -> Situation {
        if self.file != Some(file) {
            *self = History {
                file: Some(file),
                waited_at_light: false,
            };
        }
        let i = &b.intentions[k * 3..k * 3 + 3];
        let s = Situation::of(
            b.speed[k],
            [i[0], i[1], i[2]],
            expert_goes,
            self.waited_at_light,
        );
        match s {
            Situation::WaitsAtLight => self.waited_at_light = true,
            Situation::StartsAtLight | Situation::StartsOff => {}
            _ if b.speed[k] >= STANDING => self.waited_at_light = false,
            _ => {}
        }
        s
    }
}

fn row_sq_error(a: &Tensor, b: &Tensor) -> Vec<f64> {
    let d =
        (a.to_kind(Kind::Float) - b)
            .square()
            .sum_dim_intlist([1].as_slice(), false, Kind::Double);
    Vec::try_from(d.to_device(Device::Cpu)).expect("doubles")
}

impl Report {
    /// The report as a Markdown table: frames, the expert's go rate, and
    /// per network its go rate and agreement (and, for mimic networks
    /// beside a squeeze one, the relative intentions-embedding error).
    pub fn markdown(&self) -> String {
        let pct = |a: u64, n: u64| {
            if n == 0 {
                "–".to_string()
            } else {
                format!("{:.0}", 100.0 * a as f64 / n as f64)
            }
        };
        let mut head = "| situation | frames | expert goes % |".to_string();
        let mut rule = "|---|---:|---:|".to_string();
        let with_i = &self.compared;
        for (n, name) in self.names.iter().enumerate() {
            head += &format!(" {name} goes % / agrees % / ctrl err |");
            rule += "---:|";
            if with_i[n] {
                head += &format!(" {name} I err |");
                rule += "---:|";
            }
        }
        let mut out = format!("{head}\n{rule}\n");
        for s in Situation::ALL {
            let i = s.index();
            let n = self.frames[i];
            out += &format!("| {} | {n} | {} |", s.label(), pct(self.expert_goes[i], n));
            for (k, cells) in self.cells.iter().enumerate() {
                let c = cells[i];
                let err = if n == 0 {
                    "–".into()
                } else {
                    format!("{:.3}", c.control_error / n as f64)
                };
                out += &format!(" {} / {} / {err} |", pct(c.goes, n), pct(c.agrees, n));
                if with_i[k] {
                    let unit = self.intention_spread * n as f64;
                    out += &if unit > 0.0 {
                        format!(" {:.2} |", c.intention_error / unit)
                    } else {
                        " – |".into()
                    };
                }
            }
            out.push('\n');
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn situations_follow_speed_intentions_and_the_expert() {
        let free = [1.0, 1.0, 1.0];
        assert_eq!(Situation::of(0.0, free, true, false), Situation::StartsOff);
        assert_eq!(
            Situation::of(0.0, [0.0, 1.0, 1.0], false, false),
            Situation::WaitsAtLight
        );
        assert_eq!(
            Situation::of(0.0, free, true, true),
            Situation::StartsAtLight
        );
        assert_eq!(
            Situation::of(0.2, [1.0, 0.3, 1.0], false, false),
            Situation::WaitsForAgent
        );
        assert_eq!(
            Situation::of(0.2, free, false, false),
            Situation::WaitsOtherwise
        );
        assert_eq!(
            Situation::of(5.0, [0.5, 0.0, 1.0], true, true),
            Situation::MovingLight
        );
        assert_eq!(
            Situation::of(5.0, [1.0, 1.0, 0.0], false, false),
            Situation::MovingAgent
        );
        assert_eq!(
            Situation::of(5.0, free, false, false),
            Situation::MovingFree
        );
    }

    #[test]
    fn each_situation_has_its_own_row_in_table_order() {
        for (i, s) in Situation::ALL.iter().enumerate() {
            assert_eq!(s.index(), i, "{s:?}");
        }
    }

    #[test]
    fn going_is_judged_after_the_post_processing() {
        assert!(goes(0.5, 0.0));
        assert!(goes(0.5, 0.3), "no brake while the throttle is larger");
        assert!(!goes(0.3, 0.5));
        assert!(
            !goes(0.02, 0.0),
            "a negligible throttle does not move the car"
        );
    }
}
