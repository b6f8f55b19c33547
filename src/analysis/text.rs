//! Numbers and tables as text, for every command that prints them.

#![forbid(unsafe_code)]

/// `x` as a CSV field: its shortest exact form, or an empty field when it is not
/// finite. An undefined value (the success rate of no learner episodes, the t interval
/// of one seed) is an empty field in every CSV the crate writes, never `NaN` or `inf`.
pub fn csv_num(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        String::new()
    }
}

/// `x` with at least `sig` significant digits, in fixed notation when that stays
/// readable (1e-4 ≤ |x| < 1e15), else in scientific notation. Zero prints as `0`.
pub fn fmt_sig(x: f64, sig: usize) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let mag = x.abs().log10().floor() as i32;
    if (-4..15).contains(&mag) {
        let decimals = (sig as i32 - 1 - mag).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.*e}", sig - 1)
    }
}

/// Render rows as aligned columns; `right[i]` right-aligns column i.
pub fn table(header: &[&str], rows: &[Vec<String>], right: &[bool], indent: &str) -> String {
    let n = header.len();
    let mut w: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for r in rows {
        for (i, c) in r.iter().enumerate().take(n) {
            w[i] = w[i].max(c.chars().count());
        }
    }
    let line = |cells: Vec<&str>| {
        let mut s = String::from(indent);
        for (i, c) in cells.iter().enumerate() {
            let pad = w[i] - c.chars().count();
            if i > 0 {
                s.push_str("  ");
            }
            if right.get(i).copied().unwrap_or(false) {
                s.push_str(&" ".repeat(pad));
                s.push_str(c);
            } else {
                s.push_str(c);
                if i + 1 < n {
                    s.push_str(&" ".repeat(pad));
                }
            }
        }
        let mut s = s.trim_end().to_string();
        s.push('\n');
        s
    };
    let mut s = line(header.to_vec());
    for r in rows {
        s.push_str(&line(r.iter().map(String::as_str).collect()));
    }
    s
}

/// `s` as XML text or an attribute value: `&`, `<`, `>` and `"` escaped, and every
/// character XML 1.0 cannot hold (controls other than tab, newline and carriage return;
/// U+FFFE, U+FFFF) replaced by U+FFFD, so that no name from a data file can break an
/// SVG or a page.
pub fn xml_text(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\t' | '\n' | '\r' => out.push(c),
            c if c.is_control() || c == '\u{FFFE}' || c == '\u{FFFF}' => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod xml_tests {
    use super::xml_text;

    #[test]
    fn xml_text_escapes_markup_and_drops_what_xml_cannot_hold() {
        assert_eq!(xml_text("a<b>&\"c\""), "a&lt;b&gt;&amp;&quot;c&quot;");
        assert_eq!(xml_text("p\u{0}1\u{7}"), "p\u{FFFD}1\u{FFFD}");
        assert_eq!(xml_text("tab\tnl\n"), "tab\tnl\n");
        assert_eq!(xml_text("<!--<script>"), "&lt;!--&lt;script&gt;");
    }
}
