//! "Did you mean": the closest of a list of names to a misspelt one, for the error hints of the
//! study files and the law files.

/// The candidate closest to `name`, if it is close enough to be a plausible misspelling.
pub fn closest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let mut best: Option<(&str, f64)> = None;
    for c in candidates {
        let score = strsim::jaro_winkler(&name.to_ascii_lowercase(), &c.to_ascii_lowercase());
        if best.is_none_or(|(_, s)| score > s) {
            best = Some((c, score));
        }
    }
    let lev_ok = |c: &str| strsim::levenshtein(name, c) <= (c.len().max(name.len()) / 3).max(1);
    best.filter(|&(c, s)| s >= 0.85 || lev_ok(c))
        .map(|(c, _)| c)
}
