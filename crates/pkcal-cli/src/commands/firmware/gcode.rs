//! `pkcal gcode`, streamed: the input read in blocks of whole lines, each block rewritten
//! into a buffer that is written to the output's temporary file whenever it holds a
//! block, so memory stays a few MiB whatever the program's size. The output appears only
//! once the whole program is rewritten (the CLI's atomic writer): a refused line leaves
//! nothing behind.

use std::fs::File;
use std::io::{ErrorKind, Read, Write};
use std::path::Path;

use anyhow::{Context, Result, bail};
use pkcal_core::compensation::{Outside, compensate};
use pkcal_core::field::Field;
use pkcal_core::{AnyMachine, Command, LinearDelta, Mechanism, Pose};
use pkcal_firmware::precompensate::Rewriter;
use pkcal_firmware::{Home, Options};

use super::{GcodeArgs, load_delta};
use crate::commands::read_text;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, Sender, SyncSender};

use crate::output::{ensure_distinct, write_atomic_with};

/// Bytes read from the input at a time, and the output written once it holds this many.
const BLOCK: usize = 1 << 20;

/// The longest line read, bytes: G-code lines are short (a slicer's longest are its
/// thumbnail's, under 100 bytes), and a stream without line breaks must not fill memory.
const MAX_LINE_BYTES: usize = 16 << 20;

/// The largest file read whole to decode it (UTF-16), bytes.
const MAX_WHOLE_BYTES: u64 = 256 << 20;

/// `pkcal gcode`: every move rewritten so that the real machine, driven by the firmware's
/// kinematics, follows the intended path; G28 homes both to their switches.
pub fn gcode(args: &GcodeArgs) -> Result<()> {
    let mut inputs: Vec<&Path> = vec![&args.input, &args.machine];
    inputs.extend(args.firmware.as_deref());
    inputs.extend(args.map.as_deref());
    ensure_distinct(&args.output, &inputs)?;
    let real = load_delta(&args.machine, "`pkcal gcode --machine`")?;
    let firmware = firmware_geometry(args, &real)?;
    let field = match &args.map {
        None => None,
        Some(path) => {
            let machine = AnyMachine::LinearDelta(real);
            Some(pkcal_io::survey::load_map::<3>(
                &path.display().to_string(),
                &read_text(path)?,
                &machine,
            )?)
        }
    };
    let outside = match args.outside.as_str() {
        "refuse" => Outside::Refuse,
        "extrapolate" => Outside::Extrapolate,
        _ => Outside::Clamp,
    };
    let route = Route {
        real: &real,
        firmware: &firmware,
        field: field.as_ref(),
        outside,
    };
    let options = Options {
        tolerance: args.tolerance_um * 1e-3,
        home: Some(route.home()?),
        ..Options::default()
    };
    let outside_count = AtomicUsize::new(0);
    let mut rewriter = Rewriter::with_check(
        &options,
        |p: [f64; 3]| route.told(p, &outside_count),
        |p: [f64; 3]| route.check(p),
    );
    write_atomic_with(&args.output, args.force, &mut |sink| {
        rewrite_file(&args.input, &args.output, &mut rewriter, sink)
    })?;
    let counts = rewriter.counts();
    eprintln!(
        "rewrote {} moves as {} (at most {} pieces per move) to {}",
        counts.moves,
        counts.pieces,
        counts.most_pieces,
        args.output.display()
    );
    let outside_count = outside_count.into_inner();
    if outside_count > 0 {
        eprintln!(
            "note: {} points (ends and midpoints of pieces) lay outside the map's region ({} there)",
            outside_count, args.outside
        );
    }
    Ok(())
}

/// The firmware's geometry: `--firmware` (which must have no errors) or the machine's
/// nominal one.
fn firmware_geometry(args: &GcodeArgs, real: &LinearDelta) -> Result<LinearDelta> {
    let Some(path) = &args.firmware else {
        return Ok(real.to_nominal());
    };
    let fw = load_delta(path, "`pkcal gcode --firmware`")?;
    if !fw.is_nominal() {
        bail!(
            "{}: the firmware's geometry has [errors]: the firmware computes with a nominal model; give its geometry without errors",
            path.display()
        );
    }
    Ok(fw)
}

/// Rewrites the file at `input` block by block into `sink` (the output's temporary file).
///
/// Reading and rewriting run on a second thread while this one writes the finished blocks,
/// so the writes' system time (a rewrite is ~7× its input) overlaps the rewriting instead
/// of adding to it; the bytes and their order are those of a serial run. A refused line
/// stops the rewrite; a failed write stops both and is the error reported.
fn rewrite_file<F, C, E>(
    input: &Path,
    output: &Path,
    rewriter: &mut Rewriter<F, C>,
    sink: &mut dyn Write,
) -> Result<()>
where
    F: FnMut([f64; 3]) -> Result<[f64; 3], E> + Send,
    C: FnMut([f64; 3]) -> Result<(), E> + Send,
    E: core::fmt::Display,
{
    // Two blocks in flight: one being written, one being filled.
    let (full, filled) = mpsc::sync_channel::<Vec<u8>>(1);
    let (recycle, spare) = mpsc::channel::<Vec<u8>>();
    std::thread::scope(|scope| {
        let producer = scope.spawn(move || rewrite_blocks(input, rewriter, &full, &spare));
        let written = write_blocks(sink, &filled, &recycle)
            .with_context(|| format!("cannot write {}", output.display()));
        // A failed write drops the receiver, which stops the producer at its next block.
        drop(filled);
        let rewritten = producer
            .join()
            .unwrap_or_else(|_| Err(anyhow::anyhow!("the G-code rewrite stopped unexpectedly")));
        written.and(rewritten.map(|_| ()))
    })
}

/// The producer's side of [`rewrite_file`]: each block of whole lines rewritten into a
/// buffer, sent once it holds [`BLOCK`] bytes (and the rest at the end). `Ok(false)` when
/// the writer stopped taking blocks (its error is the one reported).
fn rewrite_blocks<F, C, E>(
    input: &Path,
    rewriter: &mut Rewriter<F, C>,
    full: &SyncSender<Vec<u8>>,
    spare: &Receiver<Vec<u8>>,
) -> Result<bool>
where
    F: FnMut([f64; 3]) -> Result<[f64; 3], E>,
    C: FnMut([f64; 3]) -> Result<(), E>,
    E: core::fmt::Display,
{
    let mut lines = Blocks::open(input, BLOCK)?;
    let mut out = Vec::with_capacity(2 * BLOCK);
    while let Some(text) = lines.next_lines(rewriter.lines())? {
        rewriter
            .rewrite(text, &mut out)
            .map_err(|e| anyhow::anyhow!("{}: {e}", input.display()))?;
        if out.len() >= BLOCK {
            let next = spare.try_recv().unwrap_or_else(|_| Vec::with_capacity(2 * BLOCK));
            if full.send(core::mem::replace(&mut out, next)).is_err() {
                return Ok(false);
            }
        }
    }
    Ok(full.send(out).is_ok())
}

/// The writer's side of [`rewrite_file`]: every block received written to `sink` in
/// order, its buffer handed back for reuse.
fn write_blocks(
    sink: &mut dyn Write,
    filled: &Receiver<Vec<u8>>,
    recycle: &Sender<Vec<u8>>,
) -> std::io::Result<()> {
    for mut block in filled {
        sink.write_all(&block)?;
        block.clear();
        // The producer may have finished; a buffer nobody takes is simply freed.
        let _ = recycle.send(block);
    }
    Ok(())
}

/// A text file handed out in blocks of whole lines, each checked as UTF-8 (a leading
/// byte-order mark dropped). A file that may be UTF-16 (a NUL byte near its start) is read
/// whole by [`read_text`], which decodes it or says why it cannot.
struct Blocks<'a> {
    path: &'a Path,
    file: File,
    /// Bytes read at a time.
    block: usize,
    /// Bytes read and not yet handed out start at `start`.
    buf: Vec<u8>,
    start: usize,
    /// Bytes of the file before `buf[0]`.
    offset: usize,
    eof: bool,
    /// The whole text, for a file read by [`read_text`]; taken when handed out.
    whole: Option<String>,
}

impl<'a> Blocks<'a> {
    fn open(path: &'a Path, block: usize) -> Result<Self> {
        let file = File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
        let mut blocks = Self {
            path,
            file,
            block,
            buf: Vec::with_capacity(2 * block),
            start: 0,
            offset: 0,
            eof: false,
            whole: None,
        };
        blocks.fill()?;
        if let Some(nul) = blocks.buf.iter().take(128).position(|&b| b == 0) {
            blocks.whole = Some(blocks.read_whole(nul)?);
            blocks.eof = true;
        } else if blocks.buf.starts_with("\u{feff}".as_bytes()) {
            blocks.start = 3;
        }
        Ok(blocks)
    }

    /// The whole text of a file with a NUL byte near its start (UTF-16, decoded by
    /// [`read_text`]), when it is a regular file of at most [`MAX_WHOLE_BYTES`]; any other
    /// (a device such as /dev/zero, a pipe, a huge file) is refused at the NUL byte.
    fn read_whole(&self, nul: usize) -> Result<String> {
        let size = self.file.metadata().ok().filter(|m| m.is_file()).map(|m| m.len());
        if size.is_some_and(|len| len <= MAX_WHOLE_BYTES) {
            return read_text(self.path);
        }
        let line = self.buf[..nul].iter().filter(|&&b| b == b'\n').count() + 1;
        bail!(
            "{} cannot be read as text: line {line}, byte {} is a NUL byte (UTF-16 is read from regular files of at most {} MiB): save it as UTF-8",
            self.path.display(),
            nul + 1,
            MAX_WHOLE_BYTES >> 20
        )
    }

    /// Reads up to a block more (fewer at the end of the file).
    fn fill(&mut self) -> Result<()> {
        let len = self.buf.len();
        self.buf.resize(len + self.block, 0);
        let n = loop {
            match self.file.read(&mut self.buf[len..]) {
                Ok(n) => break n,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e).with_context(|| format!("cannot read {}", self.path.display())),
            }
        };
        self.buf.truncate(len + n);
        self.eof = n == 0;
        Ok(())
    }

    /// The next block of whole lines (the last may lack its line break), `None` at the
    /// end; `lines_before` (the lines handed out so far) places an encoding error.
    fn next_lines(&mut self, lines_before: usize) -> Result<Option<&str>> {
        if self.whole.is_some() {
            self.buf = self.whole.take().map(String::into_bytes).unwrap_or_default();
            // Handed out whole: the next call finds nothing left.
            self.start = self.buf.len();
            return Ok(Some(self.check(self.buf.len(), lines_before)?));
        }
        self.buf.drain(..self.start);
        self.offset += self.start;
        self.start = 0;
        let end = loop {
            if let Some(last) = self.buf.iter().rposition(|&b| b == b'\n') {
                break last + 1;
            }
            if self.eof {
                break self.buf.len();
            }
            if self.buf.len() > MAX_LINE_BYTES {
                bail!(
                    "{}: line {} is longer than {} MiB (no line break in bytes {} to {}): not G-code text",
                    self.path.display(),
                    lines_before + 1,
                    MAX_LINE_BYTES >> 20,
                    self.offset + 1,
                    self.offset + self.buf.len()
                );
            }
            self.fill()?;
        };
        if end == 0 {
            return Ok(None);
        }
        self.start = end;
        Ok(Some(self.check(end, lines_before)?))
    }

    /// `buf[..end]` as text, or the place of its first invalid byte.
    fn check(&self, end: usize, lines_before: usize) -> Result<&str> {
        std::str::from_utf8(&self.buf[..end]).map_err(|e| {
            let valid = &self.buf[..e.valid_up_to()];
            let line = lines_before + valid.iter().filter(|&&b| b == b'\n').count() + 1;
            anyhow::anyhow!(
                "{} cannot be read as text: not UTF-8 text (line {line}, byte {} is invalid): save it as UTF-8",
                self.path.display(),
                self.offset + e.valid_up_to() + 1
            )
        })
    }
}

/// How an intended point becomes the point the firmware is told: through the real
/// machine's inverse kinematics, or (with a map) through the command the map gives; then
/// the firmware's forward kinematics.
struct Route<'a> {
    real: &'a LinearDelta,
    firmware: &'a LinearDelta,
    field: Option<&'a Field<3>>,
    outside: Outside,
}

impl Route<'_> {
    /// Both positions after G28 (every carriage at its switch): the real machine's, by
    /// its model (and the map's error there, clamped to its region unless extrapolating),
    /// and the firmware's.
    fn home(&self) -> Result<Home> {
        let zero = Command::<3>::zeros();
        let mut intended: [f64; 3] = self
            .real
            .forward(&zero)
            .context("the real machine at its switches")?
            .into();
        if let Some(field) = self.field {
            let u = self
                .real
                .ideal_forward(&zero)
                .context("the model at its switches")?;
            let u = if matches!(self.outside, Outside::Extrapolate) {
                u
            } else {
                field.clamp(&u)
            };
            let e = field.error(&u);
            for (i, v) in intended.iter_mut().enumerate() {
                *v += e[i];
            }
        }
        let told = self
            .firmware
            .ideal_forward(&zero)
            .context("the firmware at its switches")?
            .into();
        Ok(Home { intended, told })
    }

    /// The nominal workspace's limits at an intended point (to 1 nm).
    fn check(&self, p: [f64; 3]) -> Result<(), String> {
        self.real
            .geometry()
            .check_position(&Pose::<3>::from(p), 1e-9)
            .map_err(|e| e.to_string())
    }

    /// The point the firmware is told for an intended point.
    fn told(&self, p: [f64; 3], outside: &AtomicUsize) -> Result<[f64; 3], String> {
        let pose = Pose::<3>::from(p);
        let q = match self.field {
            None => self.real.inverse(&pose).map_err(|e| e.to_string())?,
            Some(field) => {
                if !field.contains(&pose) {
                    outside.fetch_add(1, Ordering::Relaxed);
                }
                compensate(self.real, field, &pose, self.outside).map_err(|e| e.to_string())?
            }
        };
        self.firmware
            .ideal_forward(&q)
            .map(Into::into)
            .map_err(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::Blocks;

    fn file(name: &str, bytes: &[u8]) -> std::path::PathBuf {
        let path = std::env::temp_dir().join(format!("pkcal-blocks-{}-{name}", std::process::id()));
        std::fs::write(&path, bytes).expect("write");
        path
    }

    /// Every block is whole lines (the last may lack its break), and together they are
    /// the file, for blocks shorter than a line, about a line, and longer than the file.
    #[test]
    fn blocks_are_whole_lines_and_make_up_the_file() {
        let text = "G28\n; a comment of some length\n\nG1 X1 Y2 Z3\nM84 ; last, no break";
        let path = file("lines", text.as_bytes());
        for block in [1, 5, 12, 30, 1000] {
            let mut blocks = Blocks::open(&path, block).expect("opens");
            let (mut joined, mut lines) = (String::new(), 0);
            while let Some(piece) = blocks.next_lines(lines).expect("UTF-8") {
                assert!(!piece.is_empty());
                let body = piece.strip_suffix('\n').unwrap_or(piece);
                assert!(block > 1 || !body.contains('\n'), "{block}: `{piece}`");
                assert!(piece.ends_with('\n') || joined.len() + piece.len() == text.len());
                lines += piece.lines().count();
                joined.push_str(piece);
            }
            assert_eq!(joined, text, "blocks of {block} bytes");
        }
        std::fs::remove_file(path).expect("removed");
    }

    /// A byte-order mark is dropped; an invalid byte is placed by line and byte.
    #[test]
    fn a_bom_is_dropped_and_a_bad_byte_is_placed() {
        let path = file("bom", "\u{feff}G1 X1\nG1 X2\n".as_bytes());
        let mut blocks = Blocks::open(&path, 4).expect("opens");
        assert_eq!(blocks.next_lines(0).expect("text"), Some("G1 X1\n"));
        std::fs::remove_file(&path).expect("removed");
        let path = file("bad", b"G1 X1\nG1 X2\nG1 \xff X3\n");
        let mut blocks = Blocks::open(&path, 4).expect("opens");
        let mut lines = 0;
        let err = loop {
            match blocks.next_lines(lines) {
                Ok(Some(piece)) => lines += piece.lines().count(),
                Ok(None) => panic!("the bad byte was not found"),
                Err(e) => break e.to_string(),
            }
        };
        assert!(err.contains("line 3, byte 16 is invalid"), "{err}");
        std::fs::remove_file(path).expect("removed");
    }
}
