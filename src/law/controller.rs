//! A law file as a controller carries it: the checked law (interned once per text, so that the
//! controller stays `Copy` like the presets) and the values of its parameters.

use std::sync::Mutex;

use super::{compile, Law, LawErrors, MAX_LAW_DRAWS, MAX_PARAMS, NO_DRAW};
use sha2::{Digest, Sha256};

/// A checked law file and the text it was checked from.
#[derive(Debug)]
pub struct Compiled {
    /// The file as the study names it (relative to the study file, or absolute).
    pub file: String,
    /// The text that runs (recorded in study.resolved.toml).
    pub source: String,
    /// SHA-256 of `source`, lowercase hex.
    pub sha256: String,
    pub law: Law,
}

static INTERNED: Mutex<Vec<&'static Compiled>> = Mutex::new(Vec::new());

/// The law checked from `source` (named `file` in errors). The same text and name give the same
/// `&'static` entry: a process holds one copy of each law it ever ran.
pub fn intern(file: &str, source: &str) -> Result<&'static Compiled, LawErrors> {
    let mut all = INTERNED.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(c) = all.iter().find(|c| c.source == source && c.file == file) {
        return Ok(c);
    }
    let law = compile(source, file)?;
    let sha256 = Sha256::digest(source.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let c: &'static Compiled = Box::leak(Box::new(Compiled {
        file: file.to_string(),
        source: source.to_string(),
        sha256,
        law,
    }));
    all.push(c);
    Ok(c)
}

static PARAM_SETS: Mutex<Vec<&'static [f64]>> = Mutex::new(Vec::new());

/// `values` as a `&'static` slice, one copy per distinct list (bit for bit) in a process.
fn intern_params(values: &[f64]) -> &'static [f64] {
    let mut all = PARAM_SETS.lock().unwrap_or_else(|e| e.into_inner());
    let same = |p: &&&'static [f64]| {
        p.len() == values.len()
            && p.iter()
                .zip(values)
                .all(|(a, b)| a.to_bits() == b.to_bits())
    };
    if let Some(p) = all.iter().find(same) {
        return p;
    }
    let p: &'static [f64] = Box::leak(values.to_vec().into_boxed_slice());
    all.push(p);
    p
}

/// A law-file controller: the law, its parameters' values (in the law's order) and which of
/// them each instance draws for itself. The law and the values are interned, so that the
/// controller stays small and `Copy` like the presets.
#[derive(Clone, Copy)]
pub struct LawRef {
    pub compiled: &'static Compiled,
    pub params: &'static [f64],
    /// Per parameter: the slot of `Instance::law_draw` it is drawn into (`[uncertainty]`), or
    /// [`NO_DRAW`] (`params` holds its value for every instance).
    pub drawn: [u8; MAX_PARAMS],
}

impl LawRef {
    /// The law with every parameter at its default.
    pub fn new(compiled: &'static Compiled) -> Self {
        let d: Vec<f64> = compiled.law.params.iter().map(|p| p.default).collect();
        LawRef {
            compiled,
            params: intern_params(&d),
            drawn: [NO_DRAW; MAX_PARAMS],
        }
    }

    /// The same law with parameter `k` drawn per instance into slot `slot` of
    /// `Instance::law_draw`.
    pub fn with_drawn(mut self, k: usize, slot: usize) -> Self {
        assert!(slot < MAX_LAW_DRAWS, "a draw slot below MAX_LAW_DRAWS");
        self.drawn[k] = slot as u8;
        self
    }

    /// Parameter `k`'s value for the instance(s) whose drawn values are `draws` (per lane for a
    /// pack): from `draws` where it is drawn, else from `params` (0 past the law's parameters).
    #[inline(always)]
    pub fn value<T: crate::Num>(&self, k: usize, draws: &[T; MAX_LAW_DRAWS]) -> T {
        match self.drawn[k] {
            NO_DRAW => self.param(k),
            s => draws[s as usize],
        }
    }

    /// Every parameter slot's [`LawRef::value`].
    #[inline(always)]
    pub fn values<T: crate::Num>(&self, draws: &[T; MAX_LAW_DRAWS]) -> [T; MAX_PARAMS] {
        std::array::from_fn(|k| self.value(k, draws))
    }

    /// The same law with parameter `k` set to `v`.
    pub fn with_param(self, k: usize, v: f64) -> Self {
        let mut p = self.params.to_vec();
        p[k] = v;
        LawRef {
            params: intern_params(&p),
            ..self
        }
    }

    /// Parameter `k`'s value as a lane value (0 past the law's parameters).
    #[inline(always)]
    pub fn param<T: crate::Num>(&self, k: usize) -> T {
        T::c(self.params.get(k).copied().unwrap_or(0.0))
    }

    pub fn law(&self) -> &'static Law {
        &self.compiled.law
    }

    /// `(name, slot)` of every parameter drawn per instance, in the law's order.
    pub fn drawn_slots(&self) -> impl Iterator<Item = (&'static str, u8)> + '_ {
        self.compiled
            .law
            .params
            .iter()
            .zip(self.drawn)
            .filter(|(_, s)| *s != NO_DRAW)
            .map(|(d, s)| (d.name.as_str(), s))
    }

    /// `(name, value)` of every parameter, in the law's order.
    pub fn param_values(&self) -> impl Iterator<Item = (&'static str, f64)> + '_ {
        self.compiled
            .law
            .params
            .iter()
            .zip(self.params.iter().copied())
            .map(|(d, v)| (d.name.as_str(), v))
    }
}

impl PartialEq for LawRef {
    fn eq(&self, o: &Self) -> bool {
        std::ptr::eq(self.compiled, o.compiled)
            && self.drawn == o.drawn
            && self.params.len() == o.params.len()
            && self
                .params
                .iter()
                .zip(o.params)
                .all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

impl std::fmt::Debug for LawRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LawRef")
            .field("file", &self.compiled.file)
            .field("sha256", &self.compiled.sha256)
            .field("params", &self.param_values().collect::<Vec<_>>())
            .field("drawn", &self.drawn_slots().collect::<Vec<_>>())
            .finish()
    }
}

#[derive(serde::Serialize, serde::Deserialize)]
struct LawRefRepr {
    file: String,
    source: String,
    params: Vec<(String, f64)>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    drawn: Vec<(String, u8)>,
}

impl serde::Serialize for LawRef {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        LawRefRepr {
            file: self.compiled.file.clone(),
            source: self.compiled.source.clone(),
            params: self
                .param_values()
                .map(|(n, v)| (n.to_string(), v))
                .collect(),
            drawn: self
                .drawn_slots()
                .map(|(n, v)| (n.to_string(), v))
                .collect(),
        }
        .serialize(s)
    }
}

impl<'de> serde::Deserialize<'de> for LawRef {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let r = LawRefRepr::deserialize(d)?;
        let c = intern(&r.file, &r.source).map_err(serde::de::Error::custom)?;
        let mut l = LawRef::new(c);
        for (n, v) in r.params {
            let i = c.law.param(&n).ok_or_else(|| {
                serde::de::Error::custom(format!("the law has no parameter `{n}`"))
            })?;
            l = l.with_param(i, v);
        }
        for (n, slot) in r.drawn {
            let i = c.law.param(&n).ok_or_else(|| {
                serde::de::Error::custom(format!("the law has no parameter `{n}`"))
            })?;
            if slot as usize >= MAX_LAW_DRAWS {
                return Err(serde::de::Error::custom(format!(
                    "draw slot {slot} out of range"
                )));
            }
            l = l.with_drawn(i, slot as usize);
        }
        Ok(l)
    }
}
