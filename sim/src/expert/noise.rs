//! Noise injection of the original collector (`noiser.py`, `collect.py`),
//! in simulated time: the car is pushed off its line or its speed, and the
//! expert's recovery is what the network learns.
//!
//! One event: intensity `I = base + randint(−2, 2)`; an onset of `T =
//! min_time + randint(50, 200)/100` s where `n = ±min(0.55, 0.001 + 0.03·I·t)`,
//! then a removal of another `T` s where `n = ±(min(0.55, 0.001 + 0.02·I·T)
//! − 0.03·I·t')`, which overshoots to the other sign at its end. While idle,
//! once a second an event starts with probability `freq / 61`.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::world::Control;

/// Which control a noiser disturbs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum NoiseKind {
    /// Lateral: steering spikes (`Noiser('Spike', 25, 4, 0.5)`).
    Spike,
    /// Longitudinal: throttle or brake (`Noiser('Throttle', 15, 10, 2.0)`).
    Throttle,
}

#[derive(Clone, Copy, Debug)]
enum Phase {
    Idle {
        next_check: f64,
    },
    Onset {
        start: f64,
        length: f64,
        sign: f64,
        intensity: f64,
    },
    Removal {
        start: f64,
        length: f64,
        sign: f64,
        intensity: f64,
    },
}

/// One noise source.
#[derive(Clone, Debug)]
pub struct Noiser {
    kind: NoiseKind,
    freq: f64,
    base: f64,
    min_time: f64,
    phase: Phase,
    length: f64,
}

impl Noiser {
    /// The original's noiser of `kind`.
    pub fn new(kind: NoiseKind, rng: &mut ChaCha8Rng) -> Self {
        let (freq, base, min_time) = match kind {
            NoiseKind::Spike => (25.0, 4.0, 0.5),
            NoiseKind::Throttle => (15.0, 10.0, 2.0),
        };
        Self {
            kind,
            freq,
            base,
            min_time,
            phase: Phase::Idle { next_check: 1.0 },
            length: min_time + rng.random_range(50..=200) as f64 / 100.0,
        }
    }

    /// The noise value at time `t` (s); 0 while idle.
    pub fn value(&mut self, t: f64, rng: &mut ChaCha8Rng) -> f64 {
        loop {
            match self.phase {
                Phase::Idle { next_check } => {
                    if t < next_check {
                        return 0.0;
                    }
                    if rng.random_range(0.0..1.0) < self.freq / 61.0 {
                        let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                        let intensity = self.base + rng.random_range(-2..=2) as f64;
                        self.phase = Phase::Onset {
                            start: t,
                            length: self.length,
                            sign,
                            intensity,
                        };
                    } else {
                        self.phase = Phase::Idle {
                            next_check: next_check + 1.0,
                        };
                        return 0.0;
                    }
                }
                Phase::Onset {
                    start,
                    length,
                    sign,
                    intensity,
                } => {
                    let dt = t - start;
                    if dt < length {
                        return sign * (0.001 + 0.03 * intensity * dt).min(0.55);
                    }
                    self.phase = Phase::Removal {
                        start: start + length,
                        length,
                        sign,
                        intensity,
                    };
                }
                Phase::Removal {
                    start,
                    length,
                    sign,
                    intensity,
                } => {
                    let dt = t - start;
                    if dt < length {
                        let peak = (0.001 + 0.02 * intensity * length).min(0.55);
                        return sign * (peak - 0.03 * intensity * dt);
                    }
                    self.length = self.min_time + rng.random_range(50..=200) as f64 / 100.0;
                    self.phase = Phase::Idle {
                        next_check: (t + 1.0).floor(),
                    };
                    return 0.0;
                }
            }
        }
    }

    /// `control` with this source's noise at time `t` added, for a car at
    /// `v_kmh`.
    pub fn apply(&mut self, control: Control, t: f64, v_kmh: f64, rng: &mut ChaCha8Rng) -> Control {
        let n = self.value(t, rng);
        let mut c = control;
        match self.kind {
            NoiseKind::Spike => {
                c.steer = (c.steer + n * 25.0 / (2.3 * v_kmh + 5.0)).clamp(-1.0, 1.0);
            }
            NoiseKind::Throttle => {
                if n > 0.0 {
                    c.throttle = (c.throttle + n).clamp(0.0, 1.0);
                } else {
                    c.brake = (c.brake - n).clamp(0.0, 1.0);
                }
            }
        }
        c
    }
}

/// The noise of one collector episode: each kind is switched on for about
/// 20 % of episodes, independently (`randint(0, 101) < 20`).
#[derive(Clone, Debug)]
pub struct EpisodeNoise {
    lateral: Option<Noiser>,
    longitudinal: Option<Noiser>,
    rng: ChaCha8Rng,
}

impl EpisodeNoise {
    /// Draws which noises this episode has from `rng`, which then drives them.
    pub fn new(mut rng: ChaCha8Rng) -> Self {
        let longitudinal =
            (rng.random_range(0..=101) < 20).then(|| Noiser::new(NoiseKind::Throttle, &mut rng));
        let lateral =
            (rng.random_range(0..=101) < 20).then(|| Noiser::new(NoiseKind::Spike, &mut rng));
        Self {
            lateral,
            longitudinal,
            rng,
        }
    }

    /// No noise at all.
    pub fn none(rng: ChaCha8Rng) -> Self {
        Self {
            lateral: None,
            longitudinal: None,
            rng,
        }
    }

    /// Whether the episode has (lateral, longitudinal) noise.
    pub fn kinds(&self) -> (bool, bool) {
        (self.lateral.is_some(), self.longitudinal.is_some())
    }

    /// The control sent to the car: longitudinal noise first, then lateral.
    pub fn apply(&mut self, expert: Control, t: f64, v_kmh: f64) -> Control {
        let mut c = expert;
        if let Some(n) = &mut self.longitudinal {
            c = n.apply(c, t, v_kmh, &mut self.rng);
        }
        if let Some(n) = &mut self.lateral {
            c = n.apply(c, t, v_kmh, &mut self.rng);
        }
        c
    }
}
