//! `agent`: train SAM's networks, compute the squeeze embeddings, measure
//! speed.

use std::io::IsTerminal;
use std::path::PathBuf;

use agent::data::Dataset;
use agent::embed;
use agent::loss::MimicTerm;
use agent::model::IntentionSet;
use agent::speed::{self, Precision};
use agent::train::{self, MimicTargets, NetKind, Options, Pick, Profile, TrainConfig};
use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "agent",
    about = "SAM's squeeze and mimic networks: training and speed"
)]
struct Cli {
    /// Intra-op threads for libtorch (default: libtorch's choice, one per core).
    #[arg(long, global = true)]
    threads: Option<i32>,
    /// cpu, cuda, cuda:N or auto.
    #[arg(long, global = true, default_value = "auto")]
    device: String,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Train (or resume) a network.
    Train(Box<TrainArgs>),
    /// Compute and cache the squeeze network's embeddings of a dataset.
    Embed {
        /// The squeeze run directory.
        #[arg(long)]
        squeeze: PathBuf,
        /// Dataset directory.
        #[arg(long)]
        data: PathBuf,
        /// Hours of it (default: the squeeze run's).
        #[arg(long)]
        hours: Option<f64>,
        /// Which squeeze checkpoint: stale (where early stopping fired, the
        /// original's choice), best or last.
        #[arg(long, value_enum, default_value = "stale")]
        checkpoint: Pick,
    },
    /// Ship a trained run's driving weights (no optimizer state) with its
    /// settings and provenance, e.g. to models/NAME for `bench --driver NAME`.
    Ship {
        /// The run directory.
        run: PathBuf,
        /// Where to write (e.g. models/squeeze-cpu).
        #[arg(long)]
        out: PathBuf,
        /// Which checkpoint: stale (where early stopping fired), best or last.
        #[arg(long, value_enum, default_value = "stale")]
        checkpoint: Pick,
        /// A fact for the provenance record (repeatable): a command, the
        /// data, the wall time.
        #[arg(long)]
        note: Vec<String>,
        /// Refuse a run that has not reached this step, unless its early
        /// stopping fired (so that an unfinished run is not shipped).
        #[arg(long)]
        min_step: Option<u64>,
    },
    /// Open loop, by situation: how often each network goes where the
    /// expert goes (standing at a light, starting off, moving), and how
    /// well a mimic network's intentions embedding matches the squeeze
    /// network's there.
    Probe {
        /// Networks: shipped names (squeeze, sam, sam-nm, cilrs, res-nm) or run
        /// directories; a squeeze network among them is the reference for
        /// the intentions embedding.
        #[arg(required = true)]
        nets: Vec<String>,
        /// Dataset directory (e.g. data/val).
        #[arg(long)]
        data: PathBuf,
        /// Hours of it (default: all).
        #[arg(long)]
        hours: Option<f64>,
        /// Which checkpoint of each run: stale, best or last.
        #[arg(long, value_enum, default_value = "stale")]
        checkpoint: Pick,
        /// Frames per network call.
        #[arg(long, default_value_t = 64)]
        batch: usize,
    },
    /// Side-task quality of a network that estimates them (multi-task):
    /// segmentation IoU per class and mIoU, stop-intention L1.
    Quality {
        /// The run directory.
        #[arg(long)]
        run: PathBuf,
        /// Dataset directory (e.g. data/val).
        #[arg(long)]
        data: PathBuf,
        /// Frames, spread evenly over the set (0: all).
        #[arg(long, default_value_t = 2000)]
        frames: usize,
        /// Which checkpoint: stale, best or last.
        #[arg(long, value_enum, default_value = "stale")]
        checkpoint: Pick,
    },
    /// Grad-CAM: where each network looks when it decides a control, on
    /// frames of a dataset picked by situation; one PNG, a row per frame
    /// (camera, segmentation, a map per network backbone).
    Saliency {
        /// Networks: shipped names (squeeze, sam, sam-nm, cilrs, res-nm) or run
        /// directories.
        nets: Vec<String>,
        /// More networks, as `--run RUN` (the same as listing them).
        #[arg(long)]
        run: Vec<String>,
        /// Dataset directory (e.g. data/val).
        #[arg(long)]
        data: PathBuf,
        /// Hours of it (default: all).
        #[arg(long)]
        hours: Option<f64>,
        /// Only frames in this situation (the probe's rows):
        /// starts-at-light, starts-off, waits-at-light, waits-for-agent,
        /// waits-otherwise, moving-light, moving-agent, moving-free.
        #[arg(long)]
        situation: Option<String>,
        /// Frames to show, spread evenly over those that match.
        #[arg(long, default_value_t = 6)]
        frames: usize,
        /// Frames (spread evenly over those that match) whose maps are
        /// measured: the printed table of where the maps' weight lies, by
        /// segmentation class.
        #[arg(long, default_value_t = 256)]
        measure: usize,
        /// The control output the maps explain.
        #[arg(long, value_enum, default_value = "throttle")]
        output: agent::saliency::Target,
        /// Backbone layer whose feature maps are weighed (4: the usual,
        /// 3 × 7 cells; 3: 6 × 13).
        #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u8).range(1..=4))]
        layer: u8,
        /// Which checkpoint of each run: stale, best or last.
        #[arg(long, value_enum, default_value = "stale")]
        checkpoint: Pick,
        /// The figure.
        #[arg(long, default_value = "saliency.png")]
        out: PathBuf,
    },
    /// Time training steps and batch-1 inference.
    Bench {
        /// Settings whose backbone and batch are timed.
        #[arg(long, value_enum, default_value = "cpu")]
        profile: Profile,
        /// Batch for the training step (default: the profile's).
        #[arg(long)]
        batch: Option<i64>,
        /// Timed repetitions.
        #[arg(long, default_value_t = 5)]
        iters: usize,
        /// Numeric formats to time.
        #[arg(
            long,
            value_enum,
            value_delimiter = ',',
            default_value = "fp32,mixed,bf16"
        )]
        precision: Vec<Precision>,
        /// Inference batch sizes to time (the benchmark's lockstep batch
        /// drives at one of these).
        #[arg(long, value_delimiter = ',', default_value = "1,32")]
        infer_batch: Vec<i64>,
    },
}

#[derive(Args)]
struct TrainArgs {
    /// squeeze, mimic, sam-nm, cilrs, control-mimic, res-nm, multi-task or
    /// perception.
    #[arg(value_enum)]
    net: NetKind,
    /// Training dataset (a `sim collect` directory).
    #[arg(long)]
    data: PathBuf,
    /// Validation dataset (`sim collect --split val`).
    #[arg(long)]
    val: Option<PathBuf>,
    /// Run directory: checkpoints, metrics, loss.png. Re-running resumes.
    #[arg(long)]
    out: PathBuf,
    /// The squeeze run whose embeddings the mimic network imitates (or
    /// whose controls the control mimic learns). Feature mimic: a
    /// perception run here, with `--mimic-terms p,i`.
    #[arg(long, alias = "teacher")]
    squeeze: Option<PathBuf>,
    /// Which of its checkpoints gives the embeddings: stale (where early
    /// stopping fired, the original's choice), best or last.
    #[arg(long, value_enum, default_value = "stale")]
    squeeze_checkpoint: Pick,
    /// paper (ResNet34, batch 120) or cpu (small, for this machine).
    #[arg(long, value_enum, default_value = "paper")]
    profile: Profile,
    /// Override the profile's batch.
    #[arg(long)]
    batch: Option<usize>,
    /// Override the profile's hours of training data.
    #[arg(long)]
    hours: Option<f64>,
    /// Override the profile's step bound.
    #[arg(long)]
    max_steps: Option<u64>,
    /// Override the validation interval.
    #[arg(long)]
    val_every: Option<u64>,
    /// Override the checkpoint interval.
    #[arg(long)]
    checkpoint_every: Option<u64>,
    /// Seed of init, sampling and dropout.
    #[arg(long)]
    seed: Option<u64>,
    /// Stop after this step (with a checkpoint), resumable later.
    #[arg(long)]
    stop_after: Option<u64>,
    /// Numeric format. Default: for a new run `mixed` where the CPU has
    /// bfloat16 hardware (AMX / AVX-512-BF16) and `fp32` elsewhere and on
    /// CUDA; a resumed run keeps its own.
    #[arg(long, value_enum)]
    precision: Option<Precision>,
    /// Local file of torchvision-named ResNet weights (e.g. ImageNet) to
    /// start the backbones from.
    #[arg(long)]
    pretrained: Option<PathBuf>,
    /// Squeeze network only: the stop intentions it is given, `all` or a
    /// comma-separated subset of light, vehicle, pedestrian (the others are
    /// removed from the network). The paper's supplementary ablation.
    #[arg(long, default_value = "all")]
    intentions: IntentionSet,
    /// Mimic network only: the mimic-loss terms kept, of p (perception /
    /// segmentation), m (speed), i (intentions); the others get weight 0.
    /// Only p,m or only i,m are the paper's Table 5.
    #[arg(long, value_enum, value_delimiter = ',')]
    mimic_terms: Vec<MimicTerm>,
    /// Mimic network only: effective weights λ' of the terms, e.g.
    /// `p=0.0144,i=0.0576` (defaults: the original's p=0.0288, m=0.0094,
    /// i=0.0288, the paper's "0.03"); the paper's λ' ablation halves and
    /// doubles p and i.
    #[arg(long)]
    mimic_weights: Option<String>,
    /// Mimic network only: the mimic loss sees the first H hours of the
    /// training data, the control loss all of them (0 = SAM-NM's loss; the
    /// paper's annotation ablation uses 5 and 7 of 10).
    #[arg(long)]
    mimic_hours: Option<f64>,
    /// Squeeze network only: train (and later drive) on this perception
    /// run's estimates from RGB instead of the true segmentation and
    /// intentions — with `--init` a trained squeeze run, two-stage-F; with
    /// `--coarse`, efficient seg.
    #[arg(long)]
    perception: Option<PathBuf>,
    /// With `--perception`: pedestrians, vehicles and traffic signs
    /// coarsened to their bounding boxes (efficient seg).
    #[arg(long)]
    coarse: bool,
    /// Start from this run's weights (its stale point): the same network,
    /// e.g. the squeeze network trained on true inputs, for two-stage-F.
    #[arg(long)]
    init: Option<PathBuf>,
    /// Start every residual block as the identity (its last batch norm's
    /// weight at 0, torchvision's `zero_init_residual`); not the
    /// original's init; Res-NM's profiles start so without it.
    #[arg(long)]
    zero_residual: bool,
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let cli = Cli::parse();
    if let Some(n) = cli.threads {
        tch::set_num_threads(n);
    }
    let device = agent::device(&cli.device).map_err(anyhow::Error::msg)?;
    match cli.cmd {
        Cmd::Train(a) => train_cmd(*a, device),
        Cmd::Embed {
            squeeze,
            data,
            hours,
            checkpoint,
        } => {
            let run = train::RunDir(squeeze.clone());
            let cfg = run.read_config().context("reading the squeeze run")?;
            let ds = Dataset::open(&data, hours.or(cfg.hours))?;
            let e = embed::cached(&squeeze, checkpoint, &ds, device, true)?;
            println!(
                "{} frames ({:.2} h) embedded: {}",
                e.len(),
                ds.hours(),
                embed::cache_path(&squeeze, &ds, 0)
                    .parent()
                    .unwrap()
                    .display()
            );
            Ok(())
        }
        Cmd::Ship {
            run,
            out,
            checkpoint,
            note,
            min_step,
        } => {
            let p = agent::ship::ship(&run, checkpoint, &out, &note, min_step)?;
            println!(
                "{}: {} checkpoint of {} (step {}{}) shipped",
                out.display(),
                p.checkpoint,
                p.run,
                p.step,
                p.validation
                    .map_or(String::new(), |v| format!(", validation {v:.4}"))
            );
            Ok(())
        }
        Cmd::Probe {
            nets,
            data,
            hours,
            checkpoint,
            batch,
        } => probe_cmd(&nets, &data, hours, checkpoint, batch, device),
        Cmd::Quality {
            run,
            data,
            frames,
            checkpoint,
        } => {
            let (cfg, model, prog) = train::RunDir(run.clone())
                .load_model(device, checkpoint)
                .with_context(|| format!("loading {}", run.display()))?;
            let ds = Dataset::open(&data, None)?;
            let q = agent::quality::measure(&model, &ds, frames, cfg.batch, device)?;
            println!(
                "{} (step {}) on {}:\n\n{}",
                run.display(),
                prog.step,
                data.display(),
                q.markdown()
            );
            Ok(())
        }
        Cmd::Saliency {
            mut nets,
            run,
            data,
            hours,
            situation,
            frames,
            measure,
            output,
            layer,
            checkpoint,
            out,
        } => {
            nets.extend(run);
            let pick = Picked {
                situation,
                frames,
                measure,
                output,
                layer: layer as usize,
            };
            saliency_cmd(&nets, &data, hours, checkpoint, &pick, &out, device)
        }
        Cmd::Bench {
            profile,
            batch,
            iters,
            precision,
            infer_batch,
        } => bench_cmd(profile, batch, iters, &precision, &infer_batch, device),
    }
}

fn train_cmd(a: TrainArgs, device: tch::Device) -> Result<()> {
    let mut cfg = TrainConfig::profile(a.profile, a.net);
    if let Some(b) = a.batch {
        cfg.batch = b;
    }
    if let Some(h) = a.hours {
        cfg.hours = Some(h);
    }
    if let Some(s) = a.max_steps {
        cfg.max_steps = s;
    }
    if let Some(v) = a.val_every {
        cfg.val_every = v;
    }
    if let Some(c) = a.checkpoint_every {
        cfg.checkpoint_every = c;
    }
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    cfg.backbone.zero_residual |= a.zero_residual;
    cfg.precision = match a.precision {
        Some(p) => p,
        None if train::RunDir(a.out.clone()).config().exists() => {
            train::RunDir(a.out.clone()).read_config()?.precision
        }
        None => Precision::auto(device),
    };
    tracing::info!(precision = ?cfg.precision, "numeric format");
    cfg.pretrained = a.pretrained;
    cfg.intentions = a.intentions;
    if let Some(spec) = &a.mimic_weights {
        cfg.mimic_weights = cfg
            .mimic_weights
            .with_lambdas(spec)
            .map_err(|e| anyhow::anyhow!("--mimic-weights {e}"))?;
    }
    if !a.mimic_terms.is_empty() {
        cfg.mimic_weights = cfg.mimic_weights.only(&a.mimic_terms);
    }
    cfg.mimic_hours = a.mimic_hours;
    cfg.perception = a.perception;
    cfg.coarse = a.coarse;
    cfg.init = a.init;
    if let Err((field, why)) = cfg.check() {
        bail!("--{}: {why}", field.replace('_', "-"));
    }
    if cfg.net.mimics() {
        let [p, m, i] = cfg.mimic_weights.lambdas();
        tracing::info!(
            p = format!("{p:.4}"),
            m = format!("{m:.4}"),
            i = format!("{i:.4}"),
            hours = ?cfg.mimic_hours,
            "mimic loss weights λ'"
        );
    }
    let data = Dataset::open(&a.data, cfg.hours)?;
    let val = a
        .val
        .as_deref()
        .map(|v| Dataset::open(v, None))
        .transpose()?;
    tracing::info!(
        frames = data.len(),
        hours = format!("{:.2}", data.hours()),
        val = val.as_ref().map_or(0, |v| v.len()),
        ?device,
        "training {:?}",
        cfg.net
    );
    let mimic = match (cfg.net, &a.squeeze) {
        (NetKind::Mimic | NetKind::ControlMimic, Some(sq)) => Some(MimicTargets {
            train: embed::cached(sq, a.squeeze_checkpoint, &data, device, true)?,
            // The control mimic validates on the expert's labels, as every
            // network does; only the mimic network's score has a mimic term.
            val: val
                .as_ref()
                .filter(|_| cfg.net == NetKind::Mimic)
                .map(|v| embed::cached(sq, a.squeeze_checkpoint, v, device, true))
                .transpose()?,
        }),
        (NetKind::Mimic | NetKind::ControlMimic, None) => {
            bail!(
                "train {:?} needs --squeeze RUN (a trained squeeze run directory)",
                cfg.net
            )
        }
        (_, Some(_)) => bail!("--squeeze is only for train mimic and train control-mimic"),
        _ => None,
    };
    let opts = Options {
        device,
        progress: true,
        stop_after: a.stop_after,
    };
    let s = train::train(&cfg, &data, val.as_ref(), mimic.as_ref(), &a.out, &opts)?;
    println!(
        "{} steps ({:.2} steps/s), {}{}{}",
        s.steps,
        s.steps_per_s,
        s.last_loss.map_or(
            "no training loss logged in this run (it reached no logging step)".into(),
            |l| format!("last loss {l:.4}")
        ),
        s.best.map_or(String::new(), |(st, v)| format!(
            ", best validation {v:.4} at step {st}"
        )),
        if s.stopped { ", stopped early" } else { "" }
    );
    println!("run: {}", a.out.display());
    Ok(())
}

fn probe_cmd(
    nets: &[String],
    data: &std::path::Path,
    hours: Option<f64>,
    pick: Pick,
    batch: usize,
    device: tch::Device,
) -> Result<()> {
    let ds = Dataset::open(data, hours)?;
    let models = load_nets(nets, pick, device)?;
    let refs: Vec<agent::probe::Probed> = models
        .iter()
        .map(|(name, model, mimics)| agent::probe::Probed {
            name,
            model,
            mimics: *mimics,
        })
        .collect();
    let report = agent::probe::probe(&refs, &ds, batch, device, true)?;
    println!(
        "{} frames of {} ({:.2} h); standing = slower than {} m/s; goes = throttle > 0.05 and > brake after post-processing\n",
        ds.len(),
        data.display(),
        ds.hours(),
        agent::probe::STANDING
    );
    print!("{}", report.markdown());
    Ok(())
}

/// Networks named on the command line (shipped names or run
/// directories), with whether each was trained to mimic.
fn load_nets(
    nets: &[String],
    pick: Pick,
    device: tch::Device,
) -> Result<Vec<(String, agent::model::Model, bool)>> {
    nets.iter()
        .map(|n| {
            let dir = if std::path::Path::new(n).is_dir() {
                PathBuf::from(n)
            } else {
                agent::ship::shipped_dir(&format!("{n}-cpu"))
            };
            let (cfg, model, _) = train::RunDir(dir.clone())
                .load_model(device, pick)
                .with_context(|| format!("loading network '{n}' from {}", dir.display()))?;
            Ok((n.clone(), model, cfg.net == NetKind::Mimic))
        })
        .collect()
}

/// Which frames `agent saliency` shows, and what its maps explain.
struct Picked {
    situation: Option<String>,
    frames: usize,
    measure: usize,
    output: agent::saliency::Target,
    layer: usize,
}

fn saliency_cmd(
    nets: &[String],
    data: &std::path::Path,
    hours: Option<f64>,
    checkpoint: Pick,
    pick: &Picked,
    out: &std::path::Path,
    device: tch::Device,
) -> Result<()> {
    use agent::probe::Situation;
    if nets.is_empty() {
        bail!("name at least one network (squeeze, sam, sam-nm, cilrs, res-nm or a run directory)");
    }
    let want = match &pick.situation {
        None => None,
        Some(s) => Some(Situation::from_name(s).with_context(|| {
            let names: Vec<&str> = Situation::ALL.iter().map(|s| s.name()).collect();
            format!("--situation {s}: not one of {}", names.join(", "))
        })?),
    };
    let ds = Dataset::open(data, hours)?;
    let models = load_nets(nets, checkpoint, device)?;
    let situations = agent::probe::situations(&ds, std::io::stderr().is_terminal())?;
    let frames = agent::saliency::pick(&situations, want, pick.measure.max(pick.frames));
    if frames.is_empty() {
        bail!(
            "{}: no frame in situation '{}'",
            data.display(),
            pick.situation.as_deref().unwrap_or("any")
        );
    }
    let refs: Vec<(&str, &agent::model::Model)> =
        models.iter().map(|(n, m, _)| (n.as_str(), m)).collect();
    let shown =
        agent::saliency::saliency(&refs, &ds, &frames, &situations, pick.output, pick.layer)?;
    let title = format!(
        "Grad-CAM of the {:?} output at layer {} | {} | {}",
        pick.output,
        pick.layer,
        data.display(),
        want.map_or("all frames", |s| s.label())
    );
    let order: Vec<_> = shown.iter().map(|f| f.situation).collect();
    let figure: Vec<_> = agent::saliency::pick(&order, None, pick.frames)
        .into_iter()
        .map(|i| shown[i].clone())
        .collect();
    let img = agent::saliency::figure(&figure, &title);
    sim::fsutil::write_png(out, &img).with_context(|| format!("writing {}", out.display()))?;
    println!(
        "Where the maps' weight lies, by segmentation class (per cent; {} frames):\n\n{}",
        shown.len(),
        agent::saliency::shares_markdown(&agent::saliency::class_shares(&shown))
    );
    println!(
        "{}: {} of the {} frames measured, of {} ({} matching), {} maps each",
        out.display(),
        figure.len(),
        shown.len(),
        data.display(),
        situations
            .iter()
            .filter(|s| want.is_none_or(|w| **s == w))
            .count(),
        shown.first().map_or(0, |f| f.maps.len())
    );
    Ok(())
}

fn bench_cmd(
    profile: Profile,
    batch: Option<i64>,
    iters: usize,
    precisions: &[Precision],
    infer_batches: &[i64],
    device: tch::Device,
) -> Result<()> {
    let cfg = TrainConfig::profile(profile, NetKind::Squeeze);
    let n = batch.unwrap_or(cfg.batch as i64);
    println!(
        "profile {profile:?}: {:?} width {} , training batch {n}, {} threads, {device:?}",
        cfg.backbone.depth,
        cfg.backbone.width,
        tch::get_num_threads()
    );
    println!(
        "{:<9} {:<6} {:>15} {:>22}",
        "network", "format", "train step ms", "(fwd / bwd / adam)"
    );
    // One network per architecture, each with its profile's backbone
    // (Res-NM's is deeper).
    let nets = [
        NetKind::Squeeze,
        NetKind::SamNm,
        NetKind::Cilrs,
        NetKind::ResNm,
        NetKind::MultiTask,
    ];
    let configs = nets.map(|net| TrainConfig::profile(profile, net).model());
    for config in configs {
        let arch = config.arch;
        for &p in precisions {
            let t = speed::train_step(config, n, device, p, iters);
            println!(
                "{:<9} {:<6} {:>15.1} {:>22}",
                format!("{arch:?}"),
                format!("{p:?}"),
                t.total,
                format!("{:.0} / {:.1} / {:.1}", t.forward, t.backward, t.update),
            );
        }
    }
    println!(
        "\n{:<9} {:<6} {:>6} {:>10} {:>10} {:>9}",
        "network", "format", "batch", "ms/call", "ms/frame", "frames/s"
    );
    for config in configs {
        let arch = config.arch;
        for &p in precisions.iter().filter(|&&p| p != Precision::Mixed) {
            for &b in infer_batches {
                let ms = speed::inference(config, device, p, b, iters * 4);
                println!(
                    "{:<9} {:<6} {:>6} {:>10.2} {:>10.3} {:>9.0}",
                    format!("{arch:?}"),
                    format!("{p:?}"),
                    b,
                    ms,
                    ms / b as f64,
                    1e3 * b as f64 / ms
                );
            }
        }
    }
    Ok(())
}
