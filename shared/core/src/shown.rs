//! Text from a file or a flag, made safe to echo to a terminal: control
//! characters escaped (an ESC, BEL or CR in a scenario name could rewrite
//! the screen; a NUL ends a C string) and huge tokens cut (a 5 MB word in a
//! plan must not become a 5 MB error message).

/// The longest token [`token`] shows whole, in characters.
pub const TOKEN_CHARS: usize = 80;

/// `text` with every control character but newline and tab written as an
/// escape (`\x1b`, `\0`, `\r`, `\u{85}`): what a terminal shows, never does.
pub fn escaped(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '\n' | '\t' => out.push(c),
            '\0' => out.push_str("\\0"),
            '\r' => out.push_str("\\r"),
            c if (c as u32) < 0x80 && c.is_control() => out.push_str(&format!("\\x{:02x}", c as u32)),
            c if c.is_control() => out.push_str(&format!("\\u{{{:x}}}", c as u32)),
            c => out.push(c),
        }
    }
    out
}

/// One token of input for a message: escaped, and cut to its first
/// [`TOKEN_CHARS`] characters with `…` and its length when longer.
pub fn token(text: &str) -> String {
    let n = text.chars().count();
    if n <= TOKEN_CHARS {
        return escaped(text);
    }
    let head: String = text.chars().take(TOKEN_CHARS).collect();
    format!("{}… ({n} characters)", escaped(&head))
}

/// A whole message for the terminal: escaped, and every run of
/// non-whitespace longer than `max` characters cut to its start and end
/// around `…` (so a long path keeps its file name).
pub fn message(text: &str, max: usize) -> String {
    let mut out = String::with_capacity(text.len().min(4 * max));
    let mut word = String::new();
    let flush = |word: &mut String, out: &mut String| {
        let n = word.chars().count();
        if n > max {
            let tail = max / 4;
            let head: String = word.chars().take(max - tail).collect();
            let end: String = word.chars().skip(n - tail).collect();
            out.push_str(&escaped(&head));
            out.push('…');
            out.push_str(&escaped(&end));
        } else {
            out.push_str(&escaped(word));
        }
        word.clear();
    };
    for c in text.chars() {
        if c.is_whitespace() {
            flush(&mut word, &mut out);
            out.push_str(&escaped(&c.to_string()));
        } else {
            word.push(c);
        }
    }
    flush(&mut word, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_characters_are_escaped_and_text_kept() {
        assert_eq!(escaped("a\u{1b}[2J\u{7}b\rc\0d\né"), "a\\x1b[2J\\x07b\\rc\\0d\né");
        assert_eq!(escaped("\u{85}"), "\\u{85}");
    }

    #[test]
    fn long_tokens_are_cut_with_their_length() {
        let t = token(&"x".repeat(5_000_000));
        assert!(t.len() < 120 && t.ends_with("(5000000 characters)"), "{t}");
        assert_eq!(token("short"), "short");
    }

    #[test]
    fn a_message_keeps_short_words_and_the_ends_of_long_ones() {
        let m = message(&format!("plan: `{}` at /a/b/file.toml", "y".repeat(1000)), 40);
        assert!(m.starts_with("plan: `yyyy") && m.contains('…') && m.ends_with("at /a/b/file.toml"), "{m}");
        assert!(m.len() < 100, "{m}");
    }
}
