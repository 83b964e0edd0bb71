//! Reading files with the limits of the command line (docs/errors.md): a scenario or sweep file of
//! at most [`MAX_TOML_BYTES`], a file it refers to (a reference CSV, a sweep's base) of at most
//! [`MAX_CSV_BYTES`]. A larger file is refused after reading at most one byte past the limit (a
//! regular file by its size, before reading anything), so `Scenario.from_file("/dev/zero")`
//! raises at once. The messages are the CLI's, word for word (crates/ttmr-cli/src/input.rs, which
//! this follows; tests/python/test_cli_parity.py compares the two).

use std::fs;
use std::io::{self, Read};
use std::path::Path;

use ttmr_core::input::{bytes, invalid_utf8_message, utf8_position, MAX_CSV_BYTES, MAX_TOML_BYTES};
use ttmr_core::scenario::decode_utf8;
use ttmr_core::Error;

/// What is read, for its limit and for messages.
#[derive(Clone, Copy)]
enum Kind {
    /// A scenario or sweep file.
    Toml,
    /// A file a scenario or sweep refers to.
    Referenced,
}

impl Kind {
    fn limit(self) -> u64 {
        match self {
            Kind::Toml => MAX_TOML_BYTES,
            Kind::Referenced => MAX_CSV_BYTES,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Kind::Toml => "a scenario or sweep file",
            Kind::Referenced => "a file a scenario refers to (reference CSV, sweep base)",
        }
    }
}

/// Why a file was not read.
enum ReadError {
    /// It could not be opened or read.
    Io(io::Error),
    /// It is larger than its limit: `size` is its size (a regular file, `exact`) or the bytes
    /// read before stopping (a stream).
    TooLarge { size: u64, exact: bool, kind: Kind },
}

impl ReadError {
    /// What is wrong, to follow the file's name.
    fn describe(&self) -> String {
        match self {
            ReadError::Io(e) => e.to_string(),
            ReadError::TooLarge { size, exact, kind } => {
                let (limit, what) = (bytes(kind.limit()), kind.name());
                if *exact {
                    format!("is {}, more than the {limit} {what} may have", bytes(*size))
                } else {
                    format!(
                        "is more than {limit}, the most {what} may have (reading stopped after \
                         {size} bytes)"
                    )
                }
            }
        }
    }
}

/// At most `kind`'s limit of bytes from `path`.
fn read_bytes(path: &Path, kind: Kind) -> Result<Vec<u8>, ReadError> {
    let limit = kind.limit();
    let file = fs::File::open(path).map_err(ReadError::Io)?;
    let metadata = file.metadata().map_err(ReadError::Io)?;
    if metadata.is_file() && metadata.len() > limit {
        return Err(ReadError::TooLarge {
            size: metadata.len(),
            exact: true,
            kind,
        });
    }
    let mut data = Vec::new();
    file.take(limit + 1)
        .read_to_end(&mut data)
        .map_err(ReadError::Io)?;
    if data.len() as u64 > limit {
        return Err(ReadError::TooLarge {
            size: data.len() as u64,
            exact: false,
            kind,
        });
    }
    Ok(data)
}

/// A scenario or sweep file as text, named `source` in messages: its size checked, its bytes
/// checked to be UTF-8 (a bad byte is located by line and column).
pub fn read_toml(path: &Path, source: &str) -> Result<String, Error> {
    let data = read_bytes(path, Kind::Toml).map_err(|e| match e {
        ReadError::Io(error) => Error::scenario(format!("cannot read {source}: {error}")),
        too_large => Error::scenario(format!("{source} {}", too_large.describe())),
    })?;
    decode_utf8(data, source)
}

/// A file a scenario or sweep refers to, for the core's loader: an error says why in words the
/// core puts after `cannot be read: ` (its size and limit, or the line and column of a bad byte).
pub fn read_referenced(path: &Path) -> io::Result<String> {
    let data = read_bytes(path, Kind::Referenced).map_err(|e| match e {
        ReadError::Io(e) => e,
        too_large => io::Error::other(too_large.describe()),
    })?;
    String::from_utf8(data).map_err(|e| {
        let offset = e.utf8_error().valid_up_to();
        let position = utf8_position(e.as_bytes(), offset);
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "at line:column {position}: {}",
                invalid_utf8_message(e.as_bytes(), offset)
            ),
        )
    })
}
