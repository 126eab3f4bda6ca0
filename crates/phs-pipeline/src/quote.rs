//! A user's text as quoted in a message: invisible and control characters escaped, length
//! capped, so that an error message shows what was written and stays readable.

/// At most this many characters of one value quoted in a message ([`shown`]).
pub const MAX_QUOTED_CHARS: usize = 200;

/// At most this many bytes of one message ([`capped`]).
pub const MAX_MESSAGE_BYTES: usize = 4000;

/// Whether `c` is invisible or moves the text around when printed: control characters, the
/// byte-order mark, zero-width characters, soft hyphens and the bidirectional controls.
fn invisible(c: char) -> bool {
    c.is_control()
        || matches!(
            c,
            '\u{00AD}'
                | '\u{034F}'
                | '\u{061C}'
                | '\u{180E}'
                | '\u{200B}'..='\u{200F}'
                | '\u{2028}'..='\u{202E}'
                | '\u{2060}'..='\u{2069}'
                | '\u{FEFF}'
                | '\u{FFF9}'..='\u{FFFB}'
        )
}

/// Pushes `c` to `out`, escaped as `\t`, `\r`, `\0` or `\u{XXXX}` when it is invisible.
fn push_visible(out: &mut String, c: char) {
    match c {
        '\t' => out.push_str("\\t"),
        '\r' => out.push_str("\\r"),
        '\n' => out.push_str("\\n"),
        '\0' => out.push_str("\\0"),
        c if invisible(c) => out.push_str(&format!("\\u{{{:04X}}}", c as u32)),
        c => out.push(c),
    }
}

/// A user's value as quoted in a message: invisible and control characters (newlines too)
/// escaped, and at most [`MAX_QUOTED_CHARS`] characters, the rest counted as
/// `… (N more bytes)`.
pub fn shown(s: &str) -> String {
    let mut out = String::new();
    for (n, (i, c)) in s.char_indices().enumerate() {
        if n == MAX_QUOTED_CHARS {
            out.push_str(&format!("… ({} more bytes)", s.len() - i));
            break;
        }
        push_visible(&mut out, c);
    }
    out
}

/// A whole message made safe to print: newlines kept, other invisible and control characters
/// escaped, at most [`MAX_MESSAGE_BYTES`] bytes (the rest counted as `… (N more bytes)`).
pub fn capped(s: &str) -> String {
    let mut out = String::new();
    for (i, c) in s.char_indices() {
        if out.len() >= MAX_MESSAGE_BYTES {
            out.push_str(&format!("… ({} more bytes)", s.len() - i));
            break;
        }
        if c == '\n' {
            out.push('\n');
        } else {
            push_visible(&mut out, c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_in_messages_are_visible_and_short() {
        assert_eq!(shown("a\u{FEFF}b\n\t"), "a\\u{FEFF}b\\n\\t");
        let long = "x".repeat(10_000);
        let s = shown(&long);
        assert!(s.ends_with("… (9800 more bytes)"), "{s}");
        assert_eq!(s.chars().filter(|&c| c == 'x').count(), MAX_QUOTED_CHARS);
        assert_eq!(capped("one\ntwo\u{202E}"), "one\ntwo\\u{202E}");
        let c = capped(&"é".repeat(1_000_000));
        assert!(c.len() < MAX_MESSAGE_BYTES + 40, "{}", c.len());
        assert!(c.ends_with("more bytes)"), "{c}");
        assert_eq!(shown("plain `text`"), "plain `text`");
    }
}
