//! Structure-aware mutations of valid files, and the property every loader
//! must keep under them: the loader ends in `Ok` or in an error that names
//! the file — never a panic, a hang, or an allocation of gigabytes (the
//! fuzz test binaries cap the heap, see [`HEAP_CAP`]).
//!
//! The mutations are the ones damaged and hand-edited files show: cut
//! files, flipped bits, deleted, duplicated and reordered fields (lines of
//! a pretty-printed file), numbers replaced by extreme ones (huge, tiny,
//! negative, NaN, infinity, past `u64`), values replaced by the wrong type,
//! and values buried under thousands of brackets.
//!
//! Case counts: each test's default is sized for `cargo test`;
//! `SAMDRIVE_FUZZ_CASES=100000` runs every loader that many times
//! (README, "Faults and long runs").

use std::fmt::Display;
use std::sync::mpsc;
use std::time::Duration;

use proptest::prelude::*;
use proptest::test_runner::Config;

/// What one test binary's heap may hold at once. A loader that believes a
/// damaged length field asks for more, and the process aborts with the
/// size in its message: the fuzz test fails loudly.
pub const HEAP_CAP: usize = 1 << 30;

/// How long one input may take before it counts as a hang.
pub const DEADLINE: Duration = Duration::from_secs(30);

/// Numbers that break careless code.
const EXTREME_NUMBERS: &[&str] = &[
    "0",
    "-1",
    "-0.0",
    "1e308",
    "-1e308",
    "1e-320",
    "NaN",
    "inf",
    "-inf",
    "2147483648",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "-9223372036854775809",
    "340282366920938463463374607431768211456",
    "0.000001",
    "1e20",
];

/// Values of the wrong type.
const WRONG_TYPES: &[&str] = &[
    "\"x\"", "true", "[]", "()", "{}", "None", "Some(1)", "'c'", "\"\"", "null",
];

/// A position in whatever it is applied to: a fraction of its length in
/// units of 2^-64, so one value means "the same place" in a file of any
/// size (and shrinks towards the start).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct At(pub u64);

impl At {
    /// The position among `n` items (`n` > 0).
    pub fn of(self, n: usize) -> usize {
        ((n as u128 * self.0 as u128) >> 64) as usize
    }

    /// The value that lands on item `k` of `n` (for tests).
    pub fn exactly(k: usize, n: usize) -> Self {
        Self((((k as u128) << 64).div_ceil(n as u128)) as u64)
    }
}

/// Any position.
pub fn at() -> impl Strategy<Value = At> {
    any::<u64>().prop_map(At)
}

/// One change to a file.
#[derive(Clone, Debug)]
pub enum Mutation {
    /// Cut the file at a position.
    Truncate(At),
    /// XOR a byte with a non-zero mask.
    Flip(At, u8),
    /// Remove up to 64 bytes.
    DeleteBytes(At, usize),
    /// Repeat up to 64 bytes in place.
    DuplicateBytes(At, usize),
    /// Insert bytes.
    InsertBytes(At, Vec<u8>),
    /// Remove a line (a field of a pretty-printed file).
    DeleteLine(At),
    /// Repeat a line.
    DuplicateLine(At),
    /// Exchange two lines (reorder fields).
    SwapLines(At, At),
    /// Replace a number by an extreme one.
    Number(At, usize),
    /// Replace a number or string by a value of another type.
    WrongType(At, usize),
    /// Wrap a number or string in this many brackets.
    Nest(At, usize),
}

/// One byte-level mutation (what any file, binary or text, may suffer).
pub fn byte_mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        at().prop_map(Mutation::Truncate),
        (at(), 1u8..=255).prop_map(|(i, m)| Mutation::Flip(i, m)),
        (at(), 1usize..64).prop_map(|(i, n)| Mutation::DeleteBytes(i, n)),
        (at(), 1usize..64).prop_map(|(i, n)| Mutation::DuplicateBytes(i, n)),
        (at(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(i, b)| Mutation::InsertBytes(i, b)),
    ]
}

/// One mutation, any kind: byte-level ones as often as the six that read
/// the text's lines and values.
pub fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        5 => byte_mutation(),
        1 => at().prop_map(Mutation::DeleteLine),
        1 => at().prop_map(Mutation::DuplicateLine),
        1 => (at(), at()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        1 => (at(), 0..EXTREME_NUMBERS.len()).prop_map(|(i, k)| Mutation::Number(i, k)),
        1 => (at(), 0..WRONG_TYPES.len()).prop_map(|(i, k)| Mutation::WrongType(i, k)),
        1 => (at(), prop_oneof![Just(8usize), Just(300), Just(20_000)])
            .prop_map(|(i, d)| Mutation::Nest(i, d)),
    ]
}

/// One to four mutations.
pub fn mutations() -> impl Strategy<Value = Vec<Mutation>> {
    prop::collection::vec(mutation(), 1..=4)
}

/// One to four mutations meant for binary files (no line or token
/// structure).
pub fn byte_mutations() -> impl Strategy<Value = Vec<Mutation>> {
    prop::collection::vec(byte_mutation(), 1..=4)
}

/// Byte spans of the numbers in `b` (a digit, or `-` before one, and what
/// follows of digits, `.`, `e`, `E`, `+`, `-`).
fn numbers(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts =
            b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let inside_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && !inside_word {
            let mut j = i + 1;
            while j < b.len() && (b[j].is_ascii_digit() || b".eE+-".contains(&b[j])) {
                j += 1;
            }
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// Byte spans of numbers and of double-quoted strings.
fn values(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = numbers(b);
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'"' {
            let mut j = i + 1;
            while j < b.len() && b[j] != b'"' {
                j += if b[j] == b'\\' { 2 } else { 1 };
            }
            let end = (j + 1).min(b.len());
            out.push((i, end));
            i = end;
        } else {
            i += 1;
        }
    }
    out.sort();
    out
}

/// Line spans, each with its newline.
fn lines(b: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, &c) in b.iter().enumerate() {
        if c == b'\n' {
            out.push((start, i + 1));
            start = i + 1;
        }
    }
    if start < b.len() {
        out.push((start, b.len()));
    }
    out
}

fn splice(b: &mut Vec<u8>, (s, e): (usize, usize), with: &[u8]) {
    b.splice(s..e, with.iter().copied());
}

impl Mutation {
    /// Applies the mutation to `b` (a no-op where it has nothing to act on).
    pub fn apply(&self, b: &mut Vec<u8>) {
        let n = b.len();
        match self {
            Mutation::Truncate(i) => b.truncate(i.of(n + 1)),
            Mutation::Flip(i, m) if n > 0 => b[i.of(n)] ^= m,
            Mutation::DeleteBytes(i, k) if n > 0 => {
                let s = i.of(n);
                b.drain(s..(s + k).min(n));
            }
            Mutation::DuplicateBytes(i, k) if n > 0 => {
                let s = i.of(n);
                let piece = b[s..(s + k).min(n)].to_vec();
                splice(b, (s, s), &piece);
            }
            Mutation::InsertBytes(i, bytes) => splice(b, (i.of(n + 1), i.of(n + 1)), bytes),
            Mutation::DeleteLine(i) => pick(&lines(b), i).map_or((), |l| splice(b, l, b"")),
            Mutation::DuplicateLine(i) => {
                if let Some((s, e)) = pick(&lines(b), i) {
                    let piece = b[s..e].to_vec();
                    splice(b, (s, s), &piece);
                }
            }
            Mutation::SwapLines(i, j) => {
                let ls = lines(b);
                if let (Some(x), Some(y)) = (pick(&ls, i), pick(&ls, j)) {
                    let (x, y) = if x.0 <= y.0 { (x, y) } else { (y, x) };
                    if x != y {
                        let (a, c) = (b[x.0..x.1].to_vec(), b[y.0..y.1].to_vec());
                        splice(b, y, &a);
                        splice(b, x, &c);
                    }
                }
            }
            Mutation::Number(i, k) => {
                if let Some(sp) = pick(&numbers(b), i) {
                    splice(b, sp, EXTREME_NUMBERS[*k].as_bytes());
                }
            }
            Mutation::WrongType(i, k) => {
                if let Some(sp) = pick(&values(b), i) {
                    splice(b, sp, WRONG_TYPES[*k].as_bytes());
                }
            }
            Mutation::Nest(i, depth) => {
                if let Some((s, e)) = pick(&values(b), i) {
                    let mut v = "[".repeat(*depth).into_bytes();
                    v.extend_from_slice(&b[s..e]);
                    v.extend_from_slice("]".repeat(*depth).as_bytes());
                    splice(b, (s, e), &v);
                }
            }
            _ => {}
        }
    }
}

fn pick(spans: &[(usize, usize)], i: &At) -> Option<(usize, usize)> {
    (!spans.is_empty()).then(|| spans[i.of(spans.len())])
}

/// `src` with every mutation applied in turn.
pub fn mutate(src: &[u8], muts: &[Mutation]) -> Vec<u8> {
    let mut b = src.to_vec();
    for m in muts {
        m.apply(&mut b);
    }
    b
}

/// Test settings: `default_cases` inputs (or `SAMDRIVE_FUZZ_CASES`), no
/// regression files written into the source tree, short shrinking.
pub fn config(default_cases: u32) -> Config {
    let cases = std::env::var("SAMDRIVE_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default_cases);
    Config {
        cases,
        failure_persistence: None,
        max_shrink_iters: 256,
        ..Config::default()
    }
}

/// Runs one load on its own thread and judges it: `Ok`, or an error whose
/// message names `file` (its last component suffices), within
/// [`DEADLINE`]. Returns what was wrong, for `prop_assert`.
pub fn judge<E, F>(file: &str, load: F) -> Result<(), String>
where
    E: Display + Send + 'static,
    F: FnOnce() -> Result<(), E> + Send + 'static,
{
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(load));
        let _ = tx.send(r.map(|r| r.map_err(|e| e.to_string())));
    });
    match rx.recv_timeout(DEADLINE) {
        Err(_) => Err(format!("hang: no answer within {DEADLINE:?}")),
        Ok(Err(panic)) => Err(format!("panic: {}", panic_text(&panic))),
        Ok(Ok(Ok(()))) => Ok(()),
        Ok(Ok(Err(msg))) if msg.contains(file) => Ok(()),
        Ok(Ok(Err(msg))) => Err(format!("the error does not name {file}: {msg}")),
    }
}

fn panic_text(p: &Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "(no message)".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_numbers_and_strings_but_not_digits_inside_names() {
        let b = br#"Town01: (x: -1.5e3, name: "a\"b", y: 7)"#;
        let nums: Vec<&[u8]> = numbers(b).iter().map(|&(s, e)| &b[s..e]).collect();
        assert_eq!(nums, vec![&b"-1.5e3"[..], b"7"]);
        let vals: Vec<&[u8]> = values(b).iter().map(|&(s, e)| &b[s..e]).collect();
        assert_eq!(vals, vec![&b"-1.5e3"[..], br#""a\"b""#, b"7"]);
    }

    #[test]
    fn line_mutations_move_whole_lines() {
        let src = b"a: 1,\nb: 2,\nc: 3,\n";
        let i = |k| At::exactly(k, 3);
        assert_eq!(
            mutate(src, &[Mutation::DeleteLine(i(1))]),
            b"a: 1,\nc: 3,\n"
        );
        assert_eq!(
            mutate(src, &[Mutation::SwapLines(i(0), i(2))]),
            b"c: 3,\nb: 2,\na: 1,\n"
        );
        assert_eq!(
            mutate(src, &[Mutation::Nest(i(0), 2)]),
            b"a: [[1]],\nb: 2,\nc: 3,\n"
        );
    }

    #[test]
    fn judge_tells_panics_and_anonymous_errors_from_good_answers() {
        assert!(judge("f.ron", || Ok::<(), String>(())).is_ok());
        assert!(judge("f.ron", || Err::<(), _>("dir/f.ron:3: bad".to_string())).is_ok());
        assert!(judge("f.ron", || Err::<(), _>("bad".to_string())).is_err());
        let p = judge("f.ron", || -> Result<(), String> { panic!("boom") }).unwrap_err();
        assert!(p.contains("boom"), "{p}");
    }
}
