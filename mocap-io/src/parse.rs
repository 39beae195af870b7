//! The reader: BVH text to [`Bvh`], with the line and column of every problem.
//!
//! The hierarchy is small and read token by token (joint names are the rest of their line, so
//! `mixamorig:Left Arm` stays whole). The frame data is most of the file and is read line by
//! line in one pass over the bytes. Nothing recurses, so no nesting depth can overflow the stack.

use crate::bvh::{Bvh, Channel, Joint};
use crate::error::{BvhError, Problem};

/// A piece of text with the place it starts at (1-based line and column).
#[derive(Clone, Copy)]
struct Token<'a> {
    text: &'a str,
    line: usize,
    column: usize,
}

struct Cursor<'a> {
    text: &'a str,
    bytes: &'a [u8],
    pos: usize,
    line: usize,
    line_start: usize,
}

fn is_blank(byte: u8) -> bool {
    matches!(byte, b' ' | b'\t' | b'\x0b' | b'\x0c')
}

fn syntax(line: usize, column: usize, problem: Problem) -> BvhError {
    BvhError::Syntax {
        path: None,
        line,
        column,
        problem,
    }
}

impl<'a> Cursor<'a> {
    fn new(text: &'a str) -> Cursor<'a> {
        Cursor {
            text,
            bytes: text.as_bytes(),
            pos: 0,
            line: 1,
            line_start: 0,
        }
    }

    fn column_of(&self, at: usize) -> usize {
        self.text[self.line_start..at].chars().count() + 1
    }

    /// Steps over one line end (LF, CRLF or a lone CR) if the cursor is on one.
    fn eat_line_end(&mut self) -> bool {
        match self.bytes.get(self.pos) {
            Some(b'\n') => self.pos += 1,
            Some(b'\r') => {
                self.pos += 1;
                if self.bytes.get(self.pos) == Some(&b'\n') {
                    self.pos += 1;
                }
            }
            _ => return false,
        }
        self.line += 1;
        self.line_start = self.pos;
        true
    }

    fn skip_blanks(&mut self) {
        while self.bytes.get(self.pos).is_some_and(|&b| is_blank(b)) {
            self.pos += 1;
        }
    }

    fn skip_whitespace(&mut self) {
        loop {
            self.skip_blanks();
            if !self.eat_line_end() {
                return;
            }
        }
    }

    /// The next word; `{` and `}` are words of their own even when written against another.
    fn token(&mut self) -> Option<Token<'a>> {
        self.skip_whitespace();
        let start = self.pos;
        match self.bytes.get(start)? {
            b'{' | b'}' => self.pos += 1,
            _ => {
                while self
                    .bytes
                    .get(self.pos)
                    .is_some_and(|&b| !(is_blank(b) || matches!(b, b'\n' | b'\r' | b'{' | b'}')))
                {
                    self.pos += 1;
                }
            }
        }
        Some(Token {
            text: &self.text[start..self.pos],
            line: self.line,
            column: self.column_of(start),
        })
    }

    fn expect_token(&mut self, expected: &'static str) -> Result<Token<'a>, BvhError> {
        self.token().ok_or_else(|| {
            syntax(
                self.line,
                self.column_of(self.pos),
                Problem::UnexpectedEnd { expected },
            )
        })
    }

    fn expect_word(&mut self, word: &'static str, expected: &'static str) -> Result<(), BvhError> {
        let token = self.expect_token(expected)?;
        if token.text.eq_ignore_ascii_case(word) {
            Ok(())
        } else {
            Err(unexpected(token, expected))
        }
    }

    /// The rest of the current line, trimmed; the cursor stops before the line end.
    fn rest_of_line(&mut self) -> Token<'a> {
        self.skip_blanks();
        let start = self.pos;
        while self
            .bytes
            .get(self.pos)
            .is_some_and(|&b| !matches!(b, b'\n' | b'\r'))
        {
            self.pos += 1;
        }
        Token {
            text: self.text[start..self.pos].trim_end(),
            line: self.line,
            column: self.column_of(start),
        }
    }

    fn number(&mut self, expected: &'static str) -> Result<f64, BvhError> {
        let token = self.expect_token(expected)?;
        parse_value(token.text).map_err(|problem| syntax(token.line, token.column, problem))
    }
}

fn unexpected(token: Token<'_>, expected: &'static str) -> BvhError {
    syntax(
        token.line,
        token.column,
        Problem::Expected {
            expected,
            found: token.text.to_string(),
        },
    )
}

fn parse_value(text: &str) -> Result<f64, Problem> {
    match text.parse::<f64>() {
        Ok(value) if value.is_finite() => Ok(value),
        Ok(_) => Err(Problem::NotFinite(text.to_string())),
        Err(_) => Err(Problem::NotANumber(text.to_string())),
    }
}

fn parse_count(token: Token<'_>) -> Result<usize, BvhError> {
    token.text.parse::<usize>().map_err(|_| {
        syntax(
            token.line,
            token.column,
            Problem::NotACount(token.text.to_string()),
        )
    })
}

/// Per-joint bookkeeping while its block is open.
#[derive(Default, Clone, Copy)]
struct Seen {
    offset: bool,
    channels: bool,
}

/// Parses a whole BVH text (any line ends, tabs, case-insensitive keywords).
pub(crate) fn parse(text: &str) -> Result<Bvh, BvhError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut cursor = Cursor::new(text);
    cursor.expect_word("HIERARCHY", "HIERARCHY")?;
    cursor.expect_word("ROOT", "ROOT")?;
    let joints = parse_hierarchy(&mut cursor)?;
    let motion = cursor.expect_token("MOTION")?;
    if !motion.text.eq_ignore_ascii_case("MOTION") {
        let expected = if motion.text.eq_ignore_ascii_case("ROOT") {
            "MOTION (this reader takes one ROOT per file)"
        } else {
            "MOTION"
        };
        return Err(unexpected(motion, expected));
    }
    let channel_count: usize = joints.iter().map(|j| j.channels.len()).sum();
    if channel_count == 0 {
        return Err(unexpected(
            motion,
            "a CHANNELS line with at least one channel before MOTION",
        ));
    }
    let frames_line = header_line(&mut cursor, "frames:", "`Frames: <count>`")?;
    let frame_count = parse_count(frames_line)?;
    let time_line = header_line(&mut cursor, "frametime:", "`Frame Time: <seconds>`")?;
    let frame_time = parse_value(time_line.text)
        .map_err(|problem| syntax(time_line.line, time_line.column, problem))?;
    if frame_time <= 0.0 {
        return Err(syntax(
            time_line.line,
            time_line.column,
            Problem::BadFrameTime(time_line.text.to_string()),
        ));
    }
    cursor.eat_line_end();
    let values = parse_frames(&mut cursor, frame_count, channel_count, frames_line)?;
    Ok(Bvh::from_checked_parts(joints, frame_time, values))
}

/// Reads `ROOT ...` up to its closing brace (the cursor is just past `ROOT`).
fn parse_hierarchy(cursor: &mut Cursor<'_>) -> Result<Vec<Joint>, BvhError> {
    let mut joints: Vec<Joint> = Vec::new();
    let mut seen: Vec<Seen> = Vec::new();
    let mut open: Vec<usize> = Vec::new();
    let mut names = std::collections::HashSet::new();
    open_joint(cursor, &mut joints, &mut seen, &mut names, None)?;
    open.push(0);
    while let Some(&current) = open.last() {
        let token = cursor.expect_token("`}` closing a joint")?;
        let word = token.text;
        if word.eq_ignore_ascii_case("OFFSET") {
            if seen[current].offset {
                return Err(repeated(token, &joints[current], "OFFSET"));
            }
            seen[current].offset = true;
            joints[current].offset = read_offset(cursor)?;
        } else if word.eq_ignore_ascii_case("CHANNELS") {
            if seen[current].channels {
                return Err(repeated(token, &joints[current], "CHANNELS line"));
            }
            seen[current].channels = true;
            joints[current].channels = read_channels(cursor)?;
        } else if word.eq_ignore_ascii_case("JOINT") {
            let child = open_joint(cursor, &mut joints, &mut seen, &mut names, Some(current))?;
            open.push(child);
        } else if word.eq_ignore_ascii_case("End") || word.eq_ignore_ascii_case("EndSite") {
            if !word.eq_ignore_ascii_case("EndSite") {
                cursor.expect_word("Site", "`Site` after `End`")?;
            }
            if joints[current].end_site.is_some() {
                return Err(repeated(token, &joints[current], "End Site"));
            }
            cursor.expect_word("{", "`{` opening the End Site")?;
            cursor.expect_word("OFFSET", "OFFSET in the End Site")?;
            let offset = read_offset(cursor)?;
            cursor.expect_word("}", "`}` closing the End Site")?;
            joints[current].end_site = Some(offset);
        } else if word == "}" {
            if !seen[current].offset {
                return Err(syntax(
                    token.line,
                    token.column,
                    Problem::MissingOffset(joints[current].name.clone()),
                ));
            }
            open.pop();
        } else if word == "{" {
            return Err(unexpected(token, "a keyword inside the joint"));
        } else {
            return Err(syntax(
                token.line,
                token.column,
                Problem::UnknownKeyword(word.to_string()),
            ));
        }
    }
    Ok(joints)
}

/// Reads a joint's name (the rest of the line) and its opening brace; returns its index.
fn open_joint<'a>(
    cursor: &mut Cursor<'a>,
    joints: &mut Vec<Joint>,
    seen: &mut Vec<Seen>,
    names: &mut std::collections::HashSet<&'a str>,
    parent: Option<usize>,
) -> Result<usize, BvhError> {
    let line = cursor.rest_of_line();
    let (name, brace_on_line) = match line.text.strip_suffix('{') {
        Some(name) => (name.trim_end(), true),
        None => (line.text, false),
    };
    if name.is_empty() {
        return Err(syntax(line.line, line.column, Problem::EmptyName));
    }
    if name.ends_with('{') {
        // `JOINT a{{`: one brace opens the joint, the other would end the name, which no
        // writer could put back.
        return Err(unexpected(line, "a joint name and one `{`"));
    }
    if !names.insert(name) {
        return Err(syntax(
            line.line,
            line.column,
            Problem::DuplicateName(name.to_string()),
        ));
    }
    if !brace_on_line {
        cursor.expect_word("{", "`{` opening the joint")?;
    }
    joints.push(Joint {
        name: name.to_string(),
        parent,
        offset: [0.0; 3],
        channels: Vec::new(),
        end_site: None,
    });
    seen.push(Seen::default());
    Ok(joints.len() - 1)
}

fn repeated(token: Token<'_>, joint: &Joint, what: &'static str) -> BvhError {
    syntax(
        token.line,
        token.column,
        Problem::Repeated {
            joint: joint.name.clone(),
            what,
        },
    )
}

fn read_offset(cursor: &mut Cursor<'_>) -> Result<[f64; 3], BvhError> {
    Ok([
        cursor.number("the OFFSET's x")?,
        cursor.number("the OFFSET's y")?,
        cursor.number("the OFFSET's z")?,
    ])
}

fn read_channels(cursor: &mut Cursor<'_>) -> Result<Vec<Channel>, BvhError> {
    let count_token = cursor.expect_token("the channel count")?;
    let count = parse_count(count_token)?;
    if count > 6 {
        return Err(unexpected(count_token, "a channel count from 0 to 6"));
    }
    (0..count)
        .map(|_| {
            let token = cursor.expect_token("a channel name")?;
            Channel::from_name(token.text).ok_or_else(|| {
                syntax(
                    token.line,
                    token.column,
                    Problem::UnknownChannel(token.text.to_string()),
                )
            })
        })
        .collect()
}

/// Reads a `Frames:` or `Frame Time:` line however it is spaced (`Frame Time:`,
/// `FrameTime :`, `Frames:120`); returns its value as a token.
fn header_line<'a>(
    cursor: &mut Cursor<'a>,
    compact_key: &'static str,
    expected: &'static str,
) -> Result<Token<'a>, BvhError> {
    cursor.skip_whitespace();
    let line = cursor.rest_of_line();
    if line.text.is_empty() {
        return Err(syntax(
            line.line,
            line.column,
            Problem::UnexpectedEnd { expected },
        ));
    }
    // Walk the line, matching the key's letters while skipping blanks, to find where the
    // value starts.
    let mut key = compact_key.bytes().peekable();
    let mut value_start = None;
    for (index, byte) in line.text.bytes().enumerate() {
        if key.peek().is_none() {
            value_start = Some(index);
            break;
        }
        if is_blank(byte) {
            continue;
        }
        if byte.eq_ignore_ascii_case(key.peek().expect("peeked above")) {
            key.next();
        } else {
            break;
        }
    }
    let value_start = match (key.peek(), value_start) {
        (None, Some(start)) => start,
        (None, None) => line.text.len(),
        _ => return Err(unexpected(line, expected)),
    };
    let value = line.text[value_start..].trim_start();
    let offset = line.text.len() - value.len();
    if value.is_empty() {
        return Err(syntax(
            line.line,
            line.column + line.text.chars().count(),
            Problem::UnexpectedEnd { expected },
        ));
    }
    Ok(Token {
        text: value,
        line: line.line,
        column: line.column + line.text[..offset].chars().count(),
    })
}

/// Reads the frame lines: exactly `frame_count` non-blank lines of `channel_count` values.
fn parse_frames(
    cursor: &mut Cursor<'_>,
    frame_count: usize,
    channel_count: usize,
    frames_line: Token<'_>,
) -> Result<Vec<f64>, BvhError> {
    // Cap the up-front reservation: a corrupt header must not allocate a huge buffer.
    let mut values = Vec::with_capacity(frame_count.saturating_mul(channel_count).min(1 << 26));
    let bytes = cursor.bytes;
    let text = cursor.text;
    let mut frame = 0;
    loop {
        let line_begin = cursor.pos;
        let mut found = 0;
        loop {
            cursor.skip_blanks();
            let start = cursor.pos;
            while bytes
                .get(cursor.pos)
                .is_some_and(|&b| !(is_blank(b) || b == b'\n' || b == b'\r'))
            {
                cursor.pos += 1;
            }
            if start == cursor.pos {
                break;
            }
            if frame < frame_count && found < channel_count {
                let token = &text[start..cursor.pos];
                let value = parse_value(token)
                    .map_err(|problem| syntax(cursor.line, cursor.column_of(start), problem))?;
                values.push(value);
            }
            found += 1;
        }
        if found > 0 {
            if frame >= frame_count {
                let extra = 1 + count_data_lines(&text[cursor.pos..]);
                return Err(syntax(
                    cursor.line,
                    1,
                    Problem::FrameCount {
                        declared: frame_count,
                        found: frame_count + extra,
                    },
                ));
            }
            if found != channel_count {
                return Err(syntax(
                    cursor.line,
                    cursor.column_of(line_begin),
                    Problem::ValueCount {
                        frame,
                        expected: channel_count,
                        found,
                    },
                ));
            }
            frame += 1;
        }
        if !cursor.eat_line_end() {
            break;
        }
    }
    if frame != frame_count {
        return Err(syntax(
            frames_line.line,
            frames_line.column,
            Problem::FrameCount {
                declared: frame_count,
                found: frame,
            },
        ));
    }
    Ok(values)
}

fn count_data_lines(text: &str) -> usize {
    text.split(['\n', '\r'])
        .filter(|line| !line.trim().is_empty())
        .count()
}
