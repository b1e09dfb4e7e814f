//! The training loop: Adam on the original's losses, the plateau schedule,
//! validation with early stopping, checkpoints that survive a kill, JSONL
//! metrics and a loss-curve picture.
//!
//! A run lives in one directory:
//! - `config.ron`: the settings (a resumed run must match them);
//! - `last.ckpt`: model + optimizer + progress, for resuming;
//! - `stale.ckpt`: the weights where early stopping fired (what drives
//!   and what the embeddings are computed with, as in the original; see
//!   [`pick`]);
//! - `best.ckpt`: the weights at the best validation score;
//! - `metrics.jsonl`, `loss.png`.

pub mod config;
pub mod metrics;
pub mod pick;
pub mod schedule;

use std::path::{Path, PathBuf};
use std::time::Instant;

use meter::Meter;
use tch::Device;

pub use config::{NetKind, Precision, Profile, TrainConfig};
pub use pick::Pick;

use crate::checkpoint::{self, Pending, Progress};
use crate::data::loader::{Loader, read_batch};
use crate::data::{Dataset, Needs};
use crate::estimate::Estimator;
use crate::loss::{self, Embeddings};
use crate::model::Model;
use crate::optim::{Adam, Optimizer};
use crate::{CheckpointError, DataError, Error};
use metrics::Record;

/// The checkpoint of the perception run a squeeze run trains on and later
/// drives from (`TrainConfig::perception`: two-stage-F, efficient seg):
/// where its early stopping fired, as for every teacher.
pub const PERCEPTION_PICK: Pick = Pick::Stale;

/// The perception network whose estimates `config`'s run trains and drives
/// on, where it names one.
pub fn perception_of(config: &TrainConfig, device: Device) -> Result<Option<Estimator>, Error> {
    config
        .perception
        .as_deref()
        .map(|p| RunDir(p.to_path_buf()).load_estimator(PERCEPTION_PICK, config.coarse, device))
        .transpose()
}

/// Files of a run directory.
#[derive(Debug, Clone)]
pub struct RunDir(pub PathBuf);

impl RunDir {
    /// `config.ron`.
    pub fn config(&self) -> PathBuf {
        self.0.join("config.ron")
    }
    /// `last.ckpt`.
    pub fn last(&self) -> PathBuf {
        self.0.join("last.ckpt")
    }
    /// `best.ckpt`.
    pub fn best(&self) -> PathBuf {
        self.0.join("best.ckpt")
    }
    /// `stale.ckpt`.
    pub fn stale(&self) -> PathBuf {
        self.0.join("stale.ckpt")
    }
    /// `metrics.jsonl`.
    pub fn metrics(&self) -> PathBuf {
        self.0.join("metrics.jsonl")
    }
    /// `loss.png`.
    pub fn plot(&self) -> PathBuf {
        self.0.join("loss.png")
    }

    /// Reads `config.ron`.
    pub fn read_config(&self) -> Result<TrainConfig, Error> {
        let path = self.config();
        let text = std::fs::read_to_string(&path).map_err(|e| Error::Io {
            path: path.clone(),
            source: e,
        })?;
        TrainConfig::from_ron(&text, &path)
    }

    /// This perception run at checkpoint `pick` (a teacher's is its stale
    /// point) as an estimator of the squeeze network's inputs, coarsening
    /// when `coarse`.
    pub fn load_estimator(
        &self,
        pick: Pick,
        coarse: bool,
        device: Device,
    ) -> Result<Estimator, Error> {
        let (config, model, _) = self.load_model(device, pick)?;
        if config.net != NetKind::Perception {
            return Err(CheckpointError::NotPerception {
                path: self.0.clone(),
            }
            .into());
        }
        Ok(Estimator::from_model(model, coarse))
    }

    /// The trained model at the checkpoint `pick` names (see
    /// [`RunDir::checkpoint`]), with the progress saved beside it (its
    /// `step` identifies the weights).
    pub fn load_model(
        &self,
        device: Device,
        pick: Pick,
    ) -> Result<(TrainConfig, Model, Progress), Error> {
        let config = self.read_config()?;
        let path = self
            .checkpoint(pick)
            .ok_or_else(|| CheckpointError::NoCheckpoint {
                path: self.0.clone(),
            })?;
        let ck = checkpoint::load(&path)?;
        let mut model = Model::new(config.model(), device, config.seed);
        if config.precision == Precision::Bf16 {
            model.vs.bfloat16();
        }
        ck.restore_model(&mut model)?;
        Ok((config, model, ck.progress))
    }
}

/// How to run (not part of the run's identity).
#[derive(Debug, Clone)]
pub struct Options {
    /// Where the tensors live.
    pub device: Device,
    /// Show a progress bar.
    pub progress: bool,
    /// Stop (with a checkpoint) after this step, as if killed there: for
    /// tests and for running a fixed budget.
    pub stop_after: Option<u64>,
}

/// The mimic targets of a run: embeddings of the training and validation
/// frames.
#[derive(Debug)]
pub struct MimicTargets {
    /// Of the training frames, by global index.
    pub train: Embeddings,
    /// Of the validation frames.
    pub val: Option<Embeddings>,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Steps done in all.
    pub steps: u64,
    /// Mean training loss of the last logging interval of this process;
    /// `None` when it logged none (a run resumed at its end, or stopped
    /// before its first `log_every` steps).
    pub last_loss: Option<f64>,
    /// Best validation metric and its step.
    pub best: Option<(u64, f64)>,
    /// Early stopping ended the run.
    pub stopped: bool,
    /// Steps per second in this process.
    pub steps_per_s: f64,
}

fn needs(config: &TrainConfig) -> Needs {
    let arch = config.net.arch();
    if config.perception.is_some() {
        // The squeeze network's inputs are estimated from RGB.
        return Needs {
            seg: false,
            rgb: true,
        };
    }
    let rgb = arch.sees_rgb();
    Needs {
        seg: !rgb || arch.estimates_side_tasks(),
        rgb,
    }
}

/// The dropout stream of step `s`: reseeded every step so a resumed run
/// draws what the uninterrupted one would have.
fn seed_step(seed: u64, step: u64) {
    tch::manual_seed((seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ step) as i64 & i64::MAX);
}

/// Trains (or resumes) the run in `out`.
pub fn train(
    config: &TrainConfig,
    data: &Dataset,
    val: Option<&Dataset>,
    mimic: Option<&MimicTargets>,
    out: &Path,
    opts: &Options,
) -> Result<Summary, Error> {
    check_inputs(config, data, mimic, out)?;
    let run = RunDir(out.to_path_buf());
    let _lock = sim::lock::OutputLock::dir(out, "agent train")?;
    let (model, mut opt, mut progress, mut losses) = start_or_resume(config, &run, opts.device)?;
    let estimator = perception_of(config, opts.device)?;
    let end = opts
        .stop_after
        .map_or(config.max_steps, |s| s.min(config.max_steps));
    let val_set = match val {
        Some(v) => Some(ValSet::new(
            v,
            config,
            mimic.and_then(|m| m.val.as_ref()),
            estimator.as_ref(),
        )?),
        None => None,
    };
    let bar = if opts.progress {
        Meter::new("train", end, "steps")
    } else {
        Meter::hidden()
    };
    bar.set_position(progress.step);
    bar.rebase();
    let start_step = progress.step;
    let t0 = Instant::now();
    let mut last_loss = None;
    let (mut since, mut timed) = (Instant::now(), 0u64);
    if !progress.stopped && progress.step < end {
        let loader = Loader::random(
            data,
            config.batch,
            needs(config),
            config.seed,
            progress.step,
            3,
        )?;
        while progress.step < end {
            let l = step(
                config,
                &loader,
                &model,
                &mut opt,
                (mimic, estimator.as_ref()),
                opts.device,
                progress.step,
            )?;
            progress.step += 1;
            let total = l.total.double_value(&[]);
            if !total.is_finite() {
                return Err(Error::Diverged {
                    path: out.to_path_buf(),
                    value: total,
                    step: progress.step,
                });
            }
            losses.push(total as f32);
            progress.pending.add(total, l.control, l.speed, l.mimic);
            timed += 1;
            let s = progress.step;
            decay_on_plateau(config, &mut losses, &mut progress, &mut opt, s);
            if s.is_multiple_of(config.log_every) || s == config.max_steps {
                let r = record(&progress.pending, s, progress.lr, since, timed);
                let mean = progress.pending.loss / progress.pending.n.max(1) as f64;
                last_loss = Some(mean);
                progress.pending = Pending::default();
                (since, timed) = (Instant::now(), 0);
                metrics::append(&run.metrics(), &r)?;
                bar.set_message(format!("loss {mean:.4}, lr {:.1e}", progress.lr));
            }
            if let Some(v) = &val_set
                && s.is_multiple_of(config.val_every)
            {
                validate(v, &model, &run, config, &mut progress, opts.device)?;
            }
            if s.is_multiple_of(config.checkpoint_every) || s == end || progress.stopped {
                save_last(&run, &model, &opt.adam, &progress, &losses)?;
            }
            bar.set_position(s);
            if progress.stopped {
                break;
            }
        }
    }
    bar.finish();
    let dt = t0.elapsed().as_secs_f64();
    let best = progress
        .best_step
        .and_then(|b| progress.validations.iter().find(|v| v.0 == b).copied());
    Ok(Summary {
        steps: progress.step,
        last_loss,
        best,
        stopped: progress.stopped,
        steps_per_s: (progress.step - start_step) as f64 / dt.max(1e-9),
    })
}

/// Refuses a mimic network without embeddings (and embeddings without a
/// mimic network), and embeddings of another dataset.
fn check_inputs(
    config: &TrainConfig,
    data: &Dataset,
    mimic: Option<&MimicTargets>,
    out: &Path,
) -> Result<(), Error> {
    let path = out.to_path_buf();
    config
        .check()
        .map_err(|(field, why)| CheckpointError::BadSetting {
            run: path.clone(),
            field: field.to_string(),
            reason: why,
        })?;
    match (config.net.learns_from_squeeze(), mimic) {
        (true, None) => return Err(DataError::NeedsEmbeddings { path }.into()),
        (false, Some(_)) => return Err(DataError::UnwantedEmbeddings { path }.into()),
        (true, Some(m)) if m.train.len() != data.len() => {
            return Err(DataError::EmbeddingCount {
                path: data.dir.clone(),
                frames: data.len(),
                embeddings: m.train.len(),
            }
            .into());
        }
        (true, Some(m)) if config.net == NetKind::ControlMimic && m.train.c.is_none() => {
            return Err(DataError::NeedsEmbeddings { path }.into());
        }
        _ => {}
    }
    Ok(())
}

/// A new run's model, optimizer and progress (its settings written to
/// `config.ron`), or a run's state as its last checkpoint left it — when
/// it was started with the same settings.
fn start_or_resume(
    config: &TrainConfig,
    run: &RunDir,
    device: Device,
) -> Result<(Model, Optimizer, Progress, Vec<f32>), Error> {
    let mut model = Model::new(config.model(), device, config.seed);
    if let Some(w) = &config.pretrained {
        let n = model.load_backbone(w)?;
        tracing::info!(tensors = n, file = %w.display(), "backbone weights loaded");
    }
    if let (Some(dir), false) = (&config.init, run.last().exists()) {
        let path = RunDir(dir.clone())
            .checkpoint(Pick::Stale)
            .ok_or_else(|| CheckpointError::NoCheckpoint { path: dir.clone() })?;
        let ck = checkpoint::load(&path)?;
        ck.restore_model(&mut model)?;
        let step = ck.progress.step;
        tracing::info!(run = %dir.display(), step, "weights from another run");
    }
    if config.precision == Precision::Bf16 {
        model.vs.bfloat16();
    }
    let mut opt = Optimizer::new(&model, config.lr, config.precision);
    if !run.last().exists() {
        let text =
            ron::ser::to_string_pretty(config, Default::default()).expect("config serialises");
        sim::fsutil::write_atomic(&run.config(), text.as_bytes()).map_err(|e| Error::Io {
            path: run.config(),
            source: e,
        })?;
        metrics::truncate(&run.metrics(), 0)?;
        let progress = Progress {
            lr: config.lr,
            ..Default::default()
        };
        return Ok((model, opt, progress, Vec::new()));
    }
    let saved = run.read_config()?;
    if !saved.same_run(config) {
        return Err(CheckpointError::OtherSettings { path: run.config() }.into());
    }
    let ck = checkpoint::load(&run.last())?;
    ck.restore_model(&mut model)?;
    ck.restore_adam(&mut opt.adam)?;
    opt.weights_changed();
    opt.adam.lr = ck.progress.lr;
    metrics::truncate(&run.metrics(), ck.progress.step)?;
    tracing::info!(step = ck.progress.step, "resuming");
    Ok((model, opt, ck.progress, ck.losses))
}

/// One training step (the batch of step `step`, forward, loss, backward,
/// Adam); the loss it minimised.
fn step(
    config: &TrainConfig,
    loader: &Loader,
    model: &Model,
    opt: &mut Optimizer,
    (mimic, estimator): (Option<&MimicTargets>, Option<&Estimator>),
    device: Device,
    step: u64,
) -> Result<loss::Loss, Error> {
    let batch = loader.next_batch()?;
    seed_step(config.seed, step);
    let (mut input, targets) = batch.to_device(device);
    if let Some(e) = estimator {
        e.replace(&mut input);
    }
    let index = batch.index_tensor();
    let emb = mimic.map(|m| m.train.select(&index, device));
    let term = emb.as_ref().map(|targets| loss::MimicBatch {
        targets,
        weights: config.mimic_weights,
        annotated: config
            .mimic_hours
            .map(|h| crate::data::annotated(&index, h).to_device(device)),
    });
    let pred = opt.network(model).forward_t(&input, true);
    let side = match (&pred.side, &input.seg, &input.intentions) {
        (Some(side), Some(labels), Some(ints)) => Some(loss::side_task_loss(side, labels, ints)),
        _ => None,
    };
    let teacher = emb.as_ref().and_then(|e| e.c.as_ref());
    let l = match (config.net, teacher, side) {
        // The perception network learns the side tasks alone.
        (NetKind::Perception, _, Some(s)) => loss::Loss {
            control: 0.0,
            speed: 0.0,
            mimic: s.double_value(&[]),
            total: s,
        },
        (net, teacher, side) => {
            let mut l = match (net, teacher) {
                (NetKind::ControlMimic, Some(c)) => loss::loss_whitebox(&pred, &targets, c),
                _ => loss::loss_mimicking(&pred, &targets, term.as_ref()),
            };
            if let Some(s) = side {
                l.mimic += s.double_value(&[]);
                l.total = &l.total + s;
            }
            l
        }
    };
    opt.zero_grad();
    l.total.backward();
    opt.step();
    Ok(l)
}

/// The original's learning-rate rule, checked every `lr_check_every`
/// steps: cut by `lr_decay` when the training loss has not clearly fallen
/// over the last `lr_patience` steps (the history then starts afresh).
fn decay_on_plateau(
    config: &TrainConfig,
    losses: &mut Vec<f32>,
    progress: &mut Progress,
    opt: &mut Optimizer,
    s: u64,
) {
    if s.is_multiple_of(config.lr_check_every) && schedule::plateau(losses, config.lr_patience) {
        progress.lr *= config.lr_decay;
        opt.adam.lr = progress.lr;
        losses.clear();
        tracing::info!(step = s, lr = progress.lr, "learning rate decayed");
    }
}

/// A validation round at the current step: its metrics logged, `best.ckpt`
/// when it is the lowest score so far, and `stale.ckpt` (and the stop)
/// where the original's early stopping fires.
fn validate(
    v: &ValSet,
    model: &Model,
    run: &RunDir,
    config: &TrainConfig,
    progress: &mut Progress,
    device: Device,
) -> Result<(), Error> {
    let s = progress.step;
    let sums = v.evaluate(model, device)?;
    let metric = sums.score();
    metrics::append(
        &run.metrics(),
        &Record::Val {
            step: s,
            loss: metric,
            control: sums.control_mean(),
            per_command: sums.per_branch_mean().to_vec(),
        },
    )?;
    let best = progress
        .validations
        .iter()
        .map(|x| x.1)
        .fold(f64::INFINITY, f64::min);
    progress.validations.push((s, metric));
    if metric < best {
        progress.best_step = Some(s);
        checkpoint::save(&run.best(), model, None, progress, &[])?;
    }
    if schedule::stale_point(&progress.validations, config.early_stop_rounds) == Some(s) {
        progress.stopped = true;
        checkpoint::save(&run.stale(), model, None, progress, &[])?;
        tracing::info!(step = s, "early stopping: validation stopped improving");
    }
    Ok(())
}

fn save_last(
    run: &RunDir,
    model: &Model,
    adam: &Adam,
    progress: &Progress,
    losses: &[f32],
) -> Result<(), Error> {
    checkpoint::save(&run.last(), model, Some(adam), progress, losses)?;
    let records = metrics::read(&run.metrics())?;
    let title = format!("{} — step {}", run.0.display(), progress.step);
    metrics::save_plot(&run.plot(), &records, &title)
}

/// The metrics line of the interval ending at `step`.
fn record(p: &Pending, step: u64, lr: f64, since: Instant, steps_timed: u64) -> Record {
    let n = p.n.max(1) as f64;
    let dt = since.elapsed().as_secs_f64();
    Record::Train {
        step,
        loss: p.loss / n,
        control: p.control / n,
        speed: p.speed / n,
        mimic: p.mimic / n,
        lr,
        steps_per_s: if dt > 0.0 {
            steps_timed as f64 / dt
        } else {
            0.0
        },
    }
}

/// A fixed set of validation frames.
struct ValSet<'a> {
    ds: &'a Dataset,
    indices: Vec<usize>,
    needs: Needs,
    batch: usize,
    embeddings: Option<&'a Embeddings>,
    weights: loss::MimicWeights,
    drives: bool,
    estimator: Option<&'a Estimator>,
}

impl<'a> ValSet<'a> {
    fn new(
        ds: &'a Dataset,
        config: &TrainConfig,
        embeddings: Option<&'a Embeddings>,
        estimator: Option<&'a Estimator>,
    ) -> Result<Self, Error> {
        let n = if config.val_frames == 0 {
            ds.len()
        } else {
            config.val_frames.min(ds.len())
        };
        let indices = (0..n).map(|k| k * ds.len() / n).collect();
        if config.net.mimics() && embeddings.is_none() {
            return Err(DataError::ValidationNeedsEmbeddings {
                path: ds.dir.clone(),
            }
            .into());
        }
        if let Some(e) = embeddings
            && e.len() != ds.len()
        {
            return Err(DataError::EmbeddingCount {
                path: ds.dir.clone(),
                frames: ds.len(),
                embeddings: e.len(),
            }
            .into());
        }
        Ok(Self {
            ds,
            indices,
            needs: needs(config),
            batch: config.batch.max(1),
            embeddings,
            weights: config.mimic_weights,
            drives: config.net.drives(),
            estimator,
        })
    }

    /// The validation terms summed over the set, in eval mode.
    fn evaluate(&self, model: &Model, device: Device) -> Result<loss::ValSums, Error> {
        let mut readers = self.ds.readers()?;
        let mut sums = loss::ValSums::default();
        for chunk in self.indices.chunks(self.batch) {
            let b = read_batch(self.ds, &mut readers, chunk, self.needs)?;
            let (mut input, targets) = b.to_device(device);
            if let Some(e) = self.estimator {
                e.replace(&mut input);
            }
            tch::no_grad(|| {
                if !self.drives {
                    // The perception network: its side-task loss alone.
                    let out = model.net.estimate(&input);
                    if let (Some(side), Some(l), Some(i)) =
                        (&out.side, &input.seg, &input.intentions)
                    {
                        let n = chunk.len() as f64;
                        sums.add(&loss::ValSums {
                            side: loss::side_task_loss(side, l, i).double_value(&[]) * n,
                            frames: chunk.len() as u64,
                            ..Default::default()
                        });
                    }
                    return;
                }
                let out = model.net.forward_t(&input, false);
                let emb: Option<Embeddings> =
                    self.embeddings.map(|e| e.select(&b.index_tensor(), device));
                sums.add(&loss::validation(
                    &out,
                    &targets,
                    emb.as_ref(),
                    &self.weights,
                ));
            });
        }
        Ok(sums)
    }
}
