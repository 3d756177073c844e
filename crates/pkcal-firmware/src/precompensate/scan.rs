//! One line through the `gcode` crate's zero-allocation core parser: how many codes it
//! has, the first one with its argument spans, its comment, and whether the parser
//! reported anything (unknown content, an unexpected token, a bad number).

use gcode::core::{
    BlockVisitor, CommandVisitor, ControlFlow, Diagnostics, Number, ProgramVisitor, Span, TokenType, Value,
};

/// The parser's report on one line, in buffers reused from line to line.
#[derive(Debug, Default)]
pub(super) struct Scan {
    /// G, M and T codes on the line.
    pub codes: usize,
    /// The first code: its letter and major number.
    pub first: Option<(char, u32)>,
    /// The first code's arguments: letter and span of the word.
    pub args: Vec<(char, Span)>,
    /// Where the first comment starts (byte offset).
    pub comment_start: Option<usize>,
    /// The comments' spans, in order.
    pub comments: Vec<Span>,
    /// A G0–G3 code after the first code (`G17 G2 ...`, `T0 G1 ...`).
    pub later_move: bool,
    /// An N line number or a bare word address (X5 without a code) on the line.
    pub extra_words: bool,
    /// The parser reported a problem.
    pub trouble: bool,
}

impl Scan {
    /// Scans one line, reusing the buffers.
    pub fn line(&mut self, text: &str) {
        self.codes = 0;
        self.first = None;
        self.args.clear();
        self.comment_start = None;
        self.comments.clear();
        self.later_move = false;
        self.extra_words = false;
        self.trouble = false;
        gcode::core::parse(text, self);
    }

    fn start_code(&mut self, letter: char, number: Number) -> ControlFlow<CommandScan<'_>> {
        self.codes += 1;
        let record = self.codes == 1;
        if record {
            self.first = Some((letter, number.major()));
        } else if letter == 'G' && number.major() <= 3 {
            self.later_move = true;
        }
        ControlFlow::Continue(CommandScan { scan: self, record })
    }
}

/// Every diagnostic sets [`Scan::trouble`].
impl Diagnostics for Scan {
    fn emit_unknown_content(&mut self, _text: &str, _span: Span) {
        self.trouble = true;
    }
    fn emit_unexpected(&mut self, _actual: &str, _expected: &[TokenType], _span: Span) {
        self.trouble = true;
    }
    fn emit_parse_number_error(
        &mut self,
        _value: &str,
        _error: <Number as core::str::FromStr>::Err,
        _span: Span,
    ) {
        self.trouble = true;
    }
    fn emit_parse_int_error(&mut self, _value: &str, _error: core::num::ParseIntError, _span: Span) {
        self.trouble = true;
    }
}

impl ProgramVisitor for Scan {
    fn start_block(&mut self) -> ControlFlow<impl BlockVisitor + '_> {
        ControlFlow::Continue(BlockScan { scan: self })
    }
}

struct BlockScan<'a> {
    scan: &'a mut Scan,
}

impl gcode::core::HasDiagnostics for BlockScan<'_> {
    fn diagnostics(&mut self) -> &mut dyn Diagnostics {
        &mut *self.scan
    }
}

impl BlockVisitor for BlockScan<'_> {
    fn line_number(&mut self, _n: u32, _span: Span) {
        self.scan.extra_words = true;
    }
    fn comment(&mut self, _value: &str, span: Span) {
        self.scan.comment_start = Some(self.scan.comment_start.map_or(span.start, |s| s.min(span.start)));
        self.scan.comments.push(span);
    }
    /// The parser ends a command at a comment: a word after it (`G1 (c) X5`) still
    /// belongs to the line's only code, as RepRapFirmware and LinuxCNC read it. Any other
    /// bare word (before every code, or with several codes) is an extra word.
    fn word_address(&mut self, letter: char, _value: Value<'_>, span: Span) {
        if self.scan.codes == 1 && self.scan.comment_start.is_some() {
            self.scan.args.push((letter, span));
        } else {
            self.scan.extra_words = true;
        }
    }
    fn start_general_code(&mut self, number: Number) -> ControlFlow<impl CommandVisitor + '_> {
        self.scan.start_code('G', number)
    }
    fn start_miscellaneous_code(&mut self, number: Number) -> ControlFlow<impl CommandVisitor + '_> {
        self.scan.start_code('M', number)
    }
    fn start_tool_change_code(&mut self, number: Number) -> ControlFlow<impl CommandVisitor + '_> {
        self.scan.start_code('T', number)
    }
}

struct CommandScan<'a> {
    scan: &'a mut Scan,
    record: bool,
}

impl gcode::core::HasDiagnostics for CommandScan<'_> {
    fn diagnostics(&mut self) -> &mut dyn Diagnostics {
        &mut *self.scan
    }
}

impl CommandVisitor for CommandScan<'_> {
    fn argument(&mut self, letter: char, _value: Value<'_>, span: Span) {
        if self.record {
            self.scan.args.push((letter, span));
        }
    }
}
