//! Text files as meta reads them: UTF-8 (with or without a byte-order mark). A file in
//! another encoding is refused with what to do, at the line where it shows: a Latin-1
//! `°` or a UTF-16 file saved by a Windows editor is common, and reading it as if it
//! were UTF-8 would turn names and units into something else silently.

use std::path::Path;

/// Why a file is not UTF-8 text, as a sentence naming the file and what to do.
fn not_utf8(name: &str, bytes: &[u8], valid_up_to: usize) -> String {
    if bytes.starts_with(b"\xff\xfe") || bytes.starts_with(b"\xfe\xff") || looks_utf16(bytes) {
        return format!(
            "{name} is UTF-16 text (a Windows editor's \"Unicode\"): save it as UTF-8 (in Notepad: Save as, Encoding UTF-8)"
        );
    }
    let line = 1 + bytes[..valid_up_to].iter().filter(|&&b| b == b'\n').count();
    let byte = bytes[valid_up_to];
    let guess = match byte {
        0xb0 => " (a Latin-1 `°`?)",
        0xb5 => " (a Latin-1 `µ`?)",
        0xe4 | 0xf6 | 0xfc | 0xc4 | 0xd6 | 0xdc | 0xdf => " (a Latin-1 umlaut?)",
        _ => "",
    };
    format!(
        "{name}, line {line}: byte 0x{byte:02X} is not UTF-8{guess}: the file is in another encoding (Latin-1 / Windows-1252?); save it as UTF-8"
    )
}

/// Every other byte zero in the first ones: UTF-16 without a byte-order mark.
fn looks_utf16(bytes: &[u8]) -> bool {
    let head = &bytes[..bytes.len().min(64)];
    head.len() >= 4 && (head.iter().skip(1).step_by(2).all(|&b| b == 0) || head.iter().step_by(2).all(|&b| b == 0))
}

/// The refusal of a UTF-16 file (with or without its byte-order mark), if it is one.
pub fn utf16_refusal(bytes: &[u8], name: &str) -> Option<String> {
    (bytes.starts_with(b"\xff\xfe") || bytes.starts_with(b"\xfe\xff") || looks_utf16(bytes))
        .then(|| not_utf8(name, bytes, 0))
}

/// Where `bytes` stop being UTF-8, as the sentence [`decode`] refuses them with.
pub fn latin1_note(bytes: &[u8], name: &str) -> Option<String> {
    std::str::from_utf8(bytes).err().map(|e| not_utf8(name, bytes, e.valid_up_to()))
}

/// `bytes` as UTF-8 text without its byte-order mark, or why not (naming `name`).
pub fn decode(bytes: Vec<u8>, name: &str) -> Result<String, String> {
    let bytes = match bytes.strip_prefix(b"\xef\xbb\xbf") {
        Some(rest) => rest.to_vec(),
        None => bytes,
    };
    if let Some(e) = utf16_refusal(&bytes, name) {
        return Err(e);
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        not_utf8(name, e.as_bytes(), at)
    })
}

/// Read a text file as UTF-8: the I/O error or the encoding's, as a sentence naming
/// the file.
pub fn read(path: &Path) -> Result<String, String> {
    let bytes = std::fs::read(path).map_err(|e| {
        let mut why = format!("cannot read {}: {}", path.display(), crate::error::io_reason(&e));
        // a relative path that is not there: where it was looked for, the usual mistake
        // being the folder the command ran in
        if e.kind() == std::io::ErrorKind::NotFound
            && path.is_relative()
            && let Ok(here) = std::env::current_dir()
        {
            why += &format!(" in {}: check the path (a relative one starts from the current folder)", here.display());
        }
        why
    })?;
    decode(bytes, &path.display().to_string())
}

/// `n` with its noun in the right number: "1 pose", "120 poses".
pub fn count(n: usize, one: &str, many: &str) -> String {
    if n == 1 { format!("1 {one}") } else { format!("{n} {many}") }
}

/// A name or path as a message shows it: control characters (a newline in a folder
/// name) escaped, so that a name cannot forge lines in a log.
pub fn shown(s: &str) -> String {
    if !s.chars().any(char::is_control) {
        return s.to_string();
    }
    s.chars().map(|c| if c.is_control() { c.escape_default().to_string() } else { c.to_string() }).collect()
}

/// A message of several lines as a log shows it: control characters escaped but the
/// line ends, and every line after the first indented, so that no line of it (a name
/// with a newline in it) can pass for a line of meta's own.
pub fn shown_lines(s: &str) -> String {
    s.trim_end_matches('\n').split('\n').map(shown).collect::<Vec<_>>().join("\n  ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_in_names_are_escaped() {
        assert_eq!(shown("2026-12-01"), "2026-12-01");
        assert_eq!(shown("a\nDRIFT (shift): forged"), "a\\nDRIFT (shift): forged");
        assert!(!shown("x\r\ty").contains(['\r', '\t']));
        assert_eq!(shown_lines("refused:\n  - a\nDRIFT forged"), "refused:\n    - a\n  DRIFT forged");
    }

    #[test]
    fn other_encodings_say_save_as_utf8() {
        let latin1 = b"a = 1\n# 20 \xb0C\n".to_vec();
        let e = decode(latin1, "m.toml").unwrap_err();
        assert!(
            e.contains("m.toml, line 2: byte 0xB0") && e.contains("`\u{b0}`") && e.contains("save it as UTF-8"),
            "{e}"
        );
        let utf16: Vec<u8> = "a = 1\n".encode_utf16().flat_map(|u| u.to_le_bytes()).collect();
        let e = decode([b"\xff\xfe".to_vec(), utf16.clone()].concat(), "p.toml").unwrap_err();
        assert!(e.contains("p.toml is UTF-16") && e.contains("save it as UTF-8"), "{e}");
        assert!(decode(utf16, "p.toml").unwrap_err().contains("UTF-16"), "without a byte-order mark too");
        assert_eq!(decode(b"\xef\xbb\xbfx = 1".to_vec(), "b").unwrap(), "x = 1");
    }
}
