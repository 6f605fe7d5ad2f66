//! JSON lines (`jsonl:PATH` appended to a file, or `stdout`): one object per message, the
//! same fields as the pose link.

use super::sink::Sink;
use crate::Error;
use firmware_host::json::write_json;
use firmware_host::Message;
use std::io::Write;
use std::path::Path;

/// Bytes reserved for one JSON line (a pose with every DoF is about 1 KB).
const JSON_LINE_CAPACITY: usize = 4096;

/// JSON lines to a file or standard output.
pub struct JsonLines {
    out: Box<dyn Write + Send>,
    what: String,
    /// One line, reused: rendering a record allocates nothing once it has grown.
    line: Vec<u8>,
}

impl JsonLines {
    /// Appends to `path`, created if missing; its directory must exist.
    pub fn file(path: &Path) -> Result<Self, Error> {
        let f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| {
                Error::Unsupported(format!(
                    "output jsonl:{}: cannot open the file for appending ({e}); check that its directory exists and is writable",
                    path.display()
                ))
            })?;
        Ok(JsonLines {
            out: Box::new(std::io::BufWriter::new(f)),
            what: format!("{} (JSON lines)", path.display()),
            line: Vec::with_capacity(JSON_LINE_CAPACITY),
        })
    }

    /// Writes to standard output.
    pub fn stdout() -> Self {
        JsonLines {
            out: Box::new(std::io::BufWriter::new(std::io::stdout())),
            what: "stdout (JSON lines)".into(),
            line: Vec::with_capacity(JSON_LINE_CAPACITY),
        }
    }
}

impl Sink for JsonLines {
    fn describe(&self) -> String {
        self.what.clone()
    }

    fn connect(&mut self, _now_us: u64) -> bool {
        true
    }

    fn write(&mut self, msg: &Message) -> std::io::Result<()> {
        self.line.clear();
        write_json(msg, &mut self.line).map_err(std::io::Error::other)?;
        self.line.push(b'\n');
        self.out.write_all(&self.line)
    }

    fn flush(&mut self) {
        let _ = self.out.flush();
    }
}
