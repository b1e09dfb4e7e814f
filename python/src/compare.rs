//! `samdrive._native.compare`: two results folders compared episode by
//! episode, as `bench compare` does (`harness::comparison`), given back as
//! Python dicts of counts and p-values beside the markdown.

use std::path::PathBuf;

use clap::ValueEnum;
use harness::comparison::{self, CompareError, Request};
use harness::pairs::{Pairing, Tally};
use harness::table::Score;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

/// The comparison of `a` and `b` (folders of `episodes.jsonl`) under
/// `scores` (their `bench` names; the suite's own when empty), optionally
/// repetition `reps.0` of `a` against `reps.1` of `b`; with `maps`, each
/// score's map of the routes' leads written there, one PNG per town.
#[pyfunction]
#[pyo3(signature = (a, b, reps, scores, suite, maps))]
pub fn compare<'py>(
    py: Python<'py>,
    a: PathBuf,
    b: PathBuf,
    reps: Option<(u32, u32)>,
    scores: Vec<String>,
    suite: String,
    maps: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let scores = scores
        .iter()
        .map(|s| {
            Score::from_str(s, true).map_err(|_| {
                PyValueError::new_err(format!(
                    "score {s:?}: one of {}",
                    names(Score::value_variants()).join(", ")
                ))
            })
        })
        .collect::<PyResult<Vec<_>>>()?;
    let c = comparison::compare(&Request {
        a: &a,
        b: &b,
        reps,
        scores: &scores,
        suite: &suite,
    })
    .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let d = PyDict::new(py);
    d.set_item("a", &c.a)?;
    d.set_item("b", &c.b)?;
    let list = PyList::empty(py);
    for p in &c.pairings {
        list.append(pairing(py, p)?)?;
    }
    d.set_item("scores", list)?;
    d.set_item("without_pairs", names(&c.without_pairs))?;
    d.set_item("tables", c.markdown())?;
    if let Some(dir) = maps {
        // A file that cannot be written is the OS's error; the rest, the
        // input's.
        let written = c.write_maps(&dir).map_err(|e| match e {
            CompareError::Write(..) => PyOSError::new_err(e.to_string()),
            _ => PyValueError::new_err(e.to_string()),
        })?;
        d.set_item("maps", written)?;
    }
    Ok(d)
}

/// Scores by their `bench --score` names.
fn names(scores: &[Score]) -> Vec<&'static str> {
    scores.iter().map(|s| s.name()).collect()
}

/// One score's pairs: per column, in all, by route (the sign test) and
/// each route's own.
fn pairing<'py>(py: Python<'py>, p: &Pairing) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("score", p.score.name())?;
    d.set_item("title", p.score.title())?;
    let columns = PyList::empty(py);
    for ((condition, traffic), t) in &p.columns {
        let c = tally(py, t)?;
        c.set_item("condition", condition)?;
        c.set_item("traffic", traffic)?;
        columns.append(c)?;
    }
    d.set_item("columns", columns)?;
    d.set_item("total", tally(py, &p.total)?)?;
    let r = PyDict::new(py);
    r.set_item("a_ahead", p.routes.a_ahead)?;
    r.set_item("b_ahead", p.routes.b_ahead)?;
    r.set_item("even", p.routes.even)?;
    r.set_item("ln_p", p.routes.ln_p_value())?;
    r.set_item("p", p.routes.ln_p_value().exp())?;
    d.set_item("routes", r)?;
    let leads = PyList::empty(py);
    for l in &p.route_leads {
        let t = tally(py, &l.tally)?;
        t.set_item("town", &l.town)?;
        t.set_item("start", l.start)?;
        t.set_item("goal", l.goal)?;
        t.set_item("lead", l.lead())?;
        leads.append(t)?;
    }
    d.set_item("route_leads", leads)?;
    d.set_item("unmatched_a", p.unmatched_a)?;
    d.set_item("unmatched_b", p.unmatched_b)?;
    d.set_item("other_seed", p.other_seed)?;
    Ok(d)
}

/// A tally's counts and McNemar's exact p (also as its logarithm, which
/// stays finite where `p` underflows to 0).
fn tally<'py>(py: Python<'py>, t: &Tally) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("pairs", t.pairs())?;
    d.set_item("both", t.both)?;
    d.set_item("only_a", t.only_a)?;
    d.set_item("only_b", t.only_b)?;
    d.set_item("neither", t.neither)?;
    d.set_item("ln_p", t.ln_p_value())?;
    d.set_item("p", t.ln_p_value().exp())?;
    Ok(d)
}
