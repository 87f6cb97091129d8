//! A cursor over the bytes of a .msh file: text lines (the headers of
//! every file, the whole of an ASCII one) and, in binary files, numbers in
//! the file's byte order. Every error names where it happened: the line of
//! an ASCII file, the byte offset of a binary one. Declared counts are
//! checked against what is left of the file before anything is allocated.

pub(super) type Res<T> = std::result::Result<T, String>;

pub(super) struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
    /// Start of the last line or number read (for messages).
    start: usize,
    /// Line number of the last line read, 1-based.
    line_no: usize,
    /// Lines in the whole file, to bound the counts an ASCII file declares.
    total_lines: usize,
    /// A binary file: locations are byte offsets, numbers are binary.
    pub binary: bool,
    /// The file's byte order is big-endian (the endianness check int read
    /// as 1 in big-endian).
    pub big_endian: bool,
}

impl<'a> Cursor<'a> {
    pub fn new(bytes: &'a [u8]) -> Cursor<'a> {
        Cursor {
            bytes,
            pos: 0,
            start: 0,
            line_no: 0,
            total_lines: bytes.iter().filter(|&&b| b == b'\n').count() + 1,
            binary: false,
            big_endian: false,
        }
    }

    /// Where the last item read starts: "line N" (ASCII) or "byte offset N"
    /// (binary).
    pub fn at(&self) -> String {
        if self.binary {
            format!("byte offset {}", self.start)
        } else {
            format!("line {}", self.line_no)
        }
    }

    /// The next non-empty line, trimmed; None at the end of the file.
    pub fn try_line(&mut self) -> Res<Option<&'a str>> {
        while self.pos < self.bytes.len() {
            let rest = &self.bytes[self.pos..];
            let len = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
            self.start = self.pos;
            self.line_no += 1;
            self.pos += (len + 1).min(rest.len());
            let raw = &rest[..len];
            let text = std::str::from_utf8(raw).map_err(|_| {
                if self.binary {
                    format!(
                        "{}: expected a section header, found binary data (a count that does not match the data, or a truncated file?)",
                        self.at()
                    )
                } else {
                    format!(
                        "{}: not text (bytes that are not UTF-8): a binary file whose $MeshFormat line says it is ASCII, or a damaged file",
                        self.at()
                    )
                }
            })?;
            let t = text.trim();
            if !t.is_empty() {
                return Ok(Some(t));
            }
        }
        Ok(None)
    }

    /// The next non-empty line, or an error at the end of the file.
    pub fn line(&mut self) -> Res<&'a str> {
        match self.try_line()? {
            Some(l) => Ok(l),
            None => Err(format!(
                "unexpected end of file after {} (truncated?)",
                if self.binary {
                    format!("byte offset {}", self.bytes.len())
                } else {
                    format!("line {}", self.line_no)
                }
            )),
        }
    }

    /// The fields of the next line, at least `min` of them.
    pub fn fields(&mut self, what: &str, min: usize) -> Res<Vec<&'a str>> {
        let l = self.line()?;
        let v: Vec<&str> = l.split_whitespace().collect();
        if v.len() < min {
            return Err(format!(
                "{}: {what}: expected at least {min} fields, found {}",
                self.at(),
                v.len()
            ));
        }
        Ok(v)
    }

    pub fn num<T: std::str::FromStr>(&self, s: &str, what: &str) -> Res<T> {
        s.parse::<T>()
            .map_err(|_| format!("{}: {what}: '{s}' is not a valid number", self.at()))
    }

    pub fn expect_end(&mut self, section: &str) -> Res<()> {
        let l = self.line()?;
        if l != format!("$End{section}") {
            return Err(format!("{}: expected $End{section}, found '{l}'", self.at()));
        }
        Ok(())
    }

    /// A header line neither reader knows: a section (`$Periodic`,
    /// `$NodeData`, ...) is skipped to its end; anything else outside a
    /// section is an error.
    pub fn other_header(&mut self, header: &str) -> Res<()> {
        match header.strip_prefix('$') {
            Some(name) if !name.is_empty() => {
                let name = name.to_string();
                self.skip_section(&name)
            }
            _ => Err(format!(
                "{}: unexpected '{}' outside a section",
                self.at(),
                header.chars().take(40).collect::<String>()
            )),
        }
    }

    /// Skips to the line `$EndNAME` (a section we do not read). In a binary
    /// file the section's data may be binary: the bytes are searched.
    pub fn skip_section(&mut self, name: &str) -> Res<()> {
        let end = format!("$End{name}");
        if self.binary {
            let from = self.pos;
            let found = self.bytes[from..]
                .windows(end.len())
                .position(|w| w == end.as_bytes())
                .ok_or_else(|| format!("{}: section ${name} has no {end} (truncated?)", self.at()))?;
            self.pos = from + found;
            self.line()?;
            return Ok(());
        }
        loop {
            if self.line()? == end {
                return Ok(());
            }
        }
    }

    /// Refuses a declared count of items, `lines_each` lines apiece, that
    /// the rest of an ASCII file cannot hold.
    pub fn fits_lines(&self, n: usize, lines_each: usize, what: &str) -> Res<()> {
        let left = self.total_lines.saturating_sub(self.line_no);
        if n > left / lines_each.max(1) {
            return Err(format!(
                "{}: {what}: {n} declared, but the end of file comes {left} lines later (truncated, or a corrupt count?)",
                self.at()
            ));
        }
        Ok(())
    }

    /// Refuses a declared count of items, `bytes_each` bytes apiece, that
    /// the rest of a binary file cannot hold.
    pub fn fits_bytes(&self, n: usize, bytes_each: usize, what: &str) -> Res<()> {
        let left = self.bytes.len() - self.pos;
        if n > left / bytes_each.max(1) {
            return Err(format!(
                "{}: {what}: {n} declared, but the end of file comes {left} bytes later (truncated, or a corrupt count?)",
                self.at()
            ));
        }
        Ok(())
    }

    fn take<const N: usize>(&mut self, what: &str) -> Res<[u8; N]> {
        self.start = self.pos;
        let b = self
            .bytes
            .get(self.pos..self.pos + N)
            .ok_or_else(|| format!("{}: {what}: unexpected end of file (truncated?)", self.at()))?;
        self.pos += N;
        let mut a: [u8; N] = b.try_into().expect("N bytes");
        if self.big_endian {
            a.reverse();
        }
        Ok(a)
    }

    /// A binary C `int` (4 bytes).
    pub fn int(&mut self, what: &str) -> Res<i32> {
        Ok(i32::from_le_bytes(self.take::<4>(what)?))
    }

    /// A binary C `int` that must be >= 0.
    pub fn count32(&mut self, what: &str) -> Res<usize> {
        let v = self.int(what)?;
        usize::try_from(v).map_err(|_| format!("{}: {what}: {v} is negative", self.at()))
    }

    /// A binary `size_t` (8 bytes in every file Gmsh writes).
    pub fn size(&mut self, what: &str) -> Res<u64> {
        Ok(u64::from_le_bytes(self.take::<8>(what)?))
    }

    /// A binary `size_t` as a count.
    pub fn count(&mut self, what: &str) -> Res<usize> {
        let v = self.size(what)?;
        usize::try_from(v).map_err(|_| format!("{}: {what}: {v} does not fit in memory", self.at()))
    }

    /// A binary `size_t` as a tag (a node or element number).
    pub fn tag(&mut self, what: &str) -> Res<i64> {
        let v = self.size(what)?;
        i64::try_from(v).map_err(|_| format!("{}: {what}: tag {v} is too large", self.at()))
    }

    /// A binary double.
    pub fn double(&mut self, what: &str) -> Res<f64> {
        Ok(f64::from_le_bytes(self.take::<8>(what)?))
    }

    /// Reads the endianness check int that follows a binary $MeshFormat
    /// line (1 in the writer's byte order), setting the byte order.
    pub fn endianness(&mut self) -> Res<()> {
        self.start = self.pos;
        let b = self.bytes.get(self.pos..self.pos + 4).ok_or_else(|| {
            format!(
                "{}: binary $MeshFormat: the endianness check int is missing (truncated?)",
                self.at()
            )
        })?;
        self.pos += 4;
        match b {
            [1, 0, 0, 0] => self.big_endian = false,
            [0, 0, 0, 1] => self.big_endian = true,
            _ => {
                return Err(format!(
                    "{}: binary $MeshFormat: the endianness check int is {b:?}, not 1 in either byte order (a damaged file, or one saved as text on a system that changed its line ends?)",
                    self.at()
                ))
            }
        }
        Ok(())
    }
}
