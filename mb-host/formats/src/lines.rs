//! Lines out of fed byte chunks, for the text formats.

/// The longest line kept; a longer one is reported and skipped (no format writes one).
const MAX_LINE: usize = 64 * 1024;

/// The valid UTF-8 start of `head` (which may cut a character), if it is text at all.
pub(crate) fn text_prefix(head: &[u8]) -> Option<&str> {
    match std::str::from_utf8(head) {
        Ok(t) => Some(t),
        Err(e) if e.error_len().is_none() => std::str::from_utf8(head.get(..e.valid_up_to())?).ok(),
        Err(_) => None,
    }
}

/// One line: its bytes without the line end, where it starts, its 1-based number.
pub(crate) struct RawLine<'a> {
    pub bytes: &'a [u8],
    pub offset: u64,
    pub number: u64,
    /// The line was longer than [`MAX_LINE`]; `bytes` holds its start only.
    pub too_long: bool,
}

#[derive(Default)]
pub(crate) struct LineBuffer {
    buf: Vec<u8>,
    /// Start of the unread part of `buf`.
    start: usize,
    /// Where the search for the next `\n` resumes.
    scanned: usize,
    /// File offset of `buf[start]`.
    offset: u64,
    line_no: u64,
    finished: bool,
    /// Bytes of an over-long line still to drop up to its end.
    skipping: bool,
}

impl LineBuffer {
    pub fn feed(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start * 2 >= self.buf.len() {
            self.buf.drain(..self.start);
            self.scanned -= self.start;
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    pub fn finish(&mut self) {
        self.finished = true;
    }

    /// The next complete line (or, after [`finish`](Self::finish), the unterminated rest).
    pub fn next_line(&mut self) -> Option<RawLine<'_>> {
        loop {
            let rest = self.buf.get(self.scanned..).unwrap_or_default();
            let end = match rest.iter().position(|&b| b == b'\n') {
                Some(i) => self.scanned + i,
                None if self.buf.len() - self.start > MAX_LINE && !self.skipping => {
                    // Report the over-long line once, then drop it up to its end.
                    self.skipping = true;
                    let line = self.take(self.buf.len(), true);
                    return Some(line);
                }
                None if self.skipping => {
                    self.offset += (self.buf.len() - self.start) as u64;
                    self.start = self.buf.len();
                    self.scanned = self.start;
                    return None;
                }
                None if self.finished && self.start < self.buf.len() => self.buf.len(),
                None => {
                    self.scanned = self.buf.len();
                    return None;
                }
            };
            if self.skipping {
                self.skipping = false;
                self.line_no += 1;
                self.offset += (end + 1 - self.start) as u64;
                self.start = (end + 1).min(self.buf.len());
                self.scanned = self.start;
                continue;
            }
            return Some(self.take(end, false));
        }
    }

    fn take(&mut self, end: usize, too_long: bool) -> RawLine<'_> {
        let start = self.start;
        let consumed = (end + 1).min(self.buf.len());
        self.start = consumed;
        self.scanned = consumed;
        let offset = self.offset;
        self.offset += (consumed - start) as u64;
        if !too_long {
            self.line_no += 1;
        }
        let mut bytes = self.buf.get(start..end).unwrap_or_default();
        if let [head @ .., b'\r'] = bytes {
            bytes = head;
        }
        RawLine {
            bytes,
            offset,
            number: self.line_no + u64::from(too_long),
            too_long,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_come_out_whatever_the_chunking() {
        let text = b"one\r\ntwo\n\nthree";
        for chunk in 1..text.len() {
            let mut lines = LineBuffer::default();
            let mut got = Vec::new();
            for piece in text.chunks(chunk) {
                lines.feed(piece);
                while let Some(l) = lines.next_line() {
                    got.push((l.bytes.to_vec(), l.offset, l.number));
                }
            }
            lines.finish();
            while let Some(l) = lines.next_line() {
                got.push((l.bytes.to_vec(), l.offset, l.number));
            }
            let want = vec![
                (b"one".to_vec(), 0, 1),
                (b"two".to_vec(), 5, 2),
                (b"".to_vec(), 9, 3),
                (b"three".to_vec(), 10, 4),
            ];
            assert_eq!(got, want, "chunk {chunk}");
        }
    }
}
