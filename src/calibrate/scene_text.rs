//! Line-by-line edits of a scene file's TOML text that keep every comment: a key's value is
//! replaced in place (its trailing comment kept), a commented-out key (`# key = ...`) is
//! uncommented, an absent key is inserted after the last key of its section.

/// A TOML float literal of `v` (shortest text that reads back as `v`, always with a `.` or an
/// exponent so that TOML reads a float).
pub fn float(v: f64) -> String {
    let s = format!("{v}");
    if s.contains(['.', 'e', 'E']) || !v.is_finite() {
        s
    } else {
        format!("{s}.0")
    }
}

/// A TOML basic string of `s`.
pub fn string(s: &str) -> String {
    let mut o = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => o.push_str("\\\""),
            '\\' => o.push_str("\\\\"),
            c if (c as u32) < 0x20 => o.push_str(&format!("\\u{:04X}", c as u32)),
            c => o.push(c),
        }
    }
    o.push('"');
    o
}

fn header_name(line: &str) -> Option<&str> {
    let t = line.trim_start();
    if !t.starts_with('[') || t.starts_with("[[") {
        return None;
    }
    let end = t.find(']')?;
    Some(t[1..end].trim())
}

/// Does `line` set `key` (`key = ...`), or is it that line commented out (`# key = ...`)?
/// Returns (commented, byte offset of the key in the line).
fn key_line(line: &str, key: &str) -> Option<(bool, usize)> {
    let lead = line.len() - line.trim_start().len();
    let mut rest = &line[lead..];
    let mut commented = false;
    let mut off = lead;
    if let Some(r) = rest.strip_prefix('#') {
        commented = true;
        let r2 = r.trim_start();
        off += 1 + (r.len() - r2.len());
        rest = r2;
    }
    let after = rest.strip_prefix(key)?;
    if after.trim_start().starts_with('=') {
        Some((commented, off))
    } else {
        None
    }
}

/// `text` with `key` of `[section]` set to the TOML literal `value`.
pub fn set_key(text: &str, section: &str, key: &str, value: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let start = lines.iter().position(|l| header_name(l) == Some(section));
    let Some(start) = start else {
        if lines.last().is_some_and(|l| !l.trim().is_empty()) {
            lines.push(String::new());
        }
        lines.push(format!("[{section}]"));
        lines.push(format!("{key} = {value}"));
        return join(lines, text);
    };
    let end = (start + 1..lines.len())
        .find(|&i| header_name(&lines[i]).is_some())
        .unwrap_or(lines.len());
    let found: Vec<(usize, bool, usize)> = (start + 1..end)
        .filter_map(|i| key_line(&lines[i], key).map(|(c, o)| (i, c, o)))
        .collect();
    let hit = found
        .iter()
        .find(|f| !f.1)
        .or_else(|| found.first())
        .copied();
    match hit {
        Some((i, commented, off)) => {
            let line = &lines[i];
            let indent = if commented {
                line[..line.len() - line.trim_start().len()].to_string()
            } else {
                line[..off].to_string()
            };
            let eq = off + line[off..].find('=').expect("key line has =");
            let rest = &line[eq + 1..];
            // the value ends at a comment (scene values hold no '#', except inside strings)
            let (old_value, comment) = match comment_start(rest) {
                Some(h) => (&rest[..h], &rest[h..]),
                None => (rest, ""),
            };
            let mut v = format!(" {value}");
            if !comment.is_empty() {
                // keep the comment's column when the new value fits, else one space before it
                let pad = old_value.len().max(v.len() + 1);
                while v.len() < pad {
                    v.push(' ');
                }
            }
            lines[i] = format!("{indent}{key} ={v}{comment}");
        }
        None => {
            let last = (start + 1..end)
                .rev()
                .find(|&i| {
                    let t = lines[i].trim_start();
                    !t.is_empty() && !t.starts_with('#')
                })
                .unwrap_or(start);
            lines.insert(last + 1, format!("{key} = {value}"));
        }
    }
    join(lines, text)
}

/// Byte offset of a `#` that starts a comment in `s` (outside a basic string).
fn comment_start(s: &str) -> Option<usize> {
    let mut in_str = false;
    let mut esc = false;
    for (i, c) in s.char_indices() {
        match c {
            '\\' if in_str => esc = !esc,
            '"' if !esc => in_str = !in_str,
            '#' if !in_str => return Some(i),
            _ => esc = false,
        }
        if c != '\\' {
            esc = false;
        }
    }
    None
}

fn join(lines: Vec<String>, orig: &str) -> String {
    let mut s = lines.join("\n");
    if orig.ends_with('\n') {
        s.push('\n');
    }
    s
}
