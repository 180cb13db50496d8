//! A machine measured in the tracker's own coordinates (`frame = "fit"`) needs a base
//! frame link that carries the tracker -> base transform as parameters. A robot's file
//! has one (ur10); a machine tool's file builds its frame from O, LX and LY and has
//! none. [`with_base_frame`] adds it: six identified parameters `base_x .. base_rz` in a
//! `frame` link before the first link, and `identify = "auto"`, because a free base
//! frame makes some of the chain's own parameters redundant (those the first-joint
//! construction fixes by its definition of the frame), and the analysis holds them.

use super::{LinkKind, Machine, MachineError};

/// The added parameters, in the order of the frame link's fields.
pub const BASE_PARAMETERS: [(&str, &str); 6] =
    [("base_x", "mm"), ("base_y", "mm"), ("base_z", "mm"), ("base_rx", "deg"), ("base_ry", "deg"), ("base_rz", "deg")];

/// Whether the machine's first link is a `frame` whose six fields are each a parameter
/// (what the registration of a fitted frame needs).
pub fn has_base_frame(machine: &Machine) -> bool {
    match machine.links.first().map(|l| &l.kind) {
        Some(LinkKind::Frame { x, y, z, rx, ry, rz }) => {
            [x, y, z, rx, ry, rz].iter().all(|f| f.params.len() == 1 && f.joints.is_empty() && f.smooth.is_empty())
        }
        _ => false,
    }
}

/// The link [`with_base_frame`] adds.
const LINK: &str = "tracker";

/// The names of the parameters [`with_base_frame`] added to this machine (none when
/// its base frame is its own).
pub fn added_parameters(machine: &Machine) -> Vec<String> {
    match machine.links.first() {
        Some(l) if l.name == LINK && has_base_frame(machine) => {
            BASE_PARAMETERS.iter().map(|(n, _)| n.to_string()).filter(|n| machine.param_index(n).is_some()).collect()
        }
        _ => Vec::new(),
    }
}

/// The machine with a base frame link in front, or the machine itself when it has one.
/// The text (what a dataset keeps as machine.toml) is the file's, with the parameters,
/// the link and `identify = "structural"` added.
pub fn with_base_frame(machine: &Machine) -> Result<Machine, MachineError> {
    if has_base_frame(machine) {
        return Ok(machine.clone());
    }
    let invalid = |message: String| MachineError::Syntax { path: machine.source.clone(), message };
    let mut doc: toml::Table = toml::from_str(&machine.text).map_err(|e| invalid(e.to_string()))?;
    for (name, _) in BASE_PARAMETERS {
        if machine.param_index(name).is_some() {
            return Err(invalid(format!(
                "frame = \"fit\" adds a base frame with the parameter `{name}`, which this machine already has: add a first link of type \"frame\" with x .. rz each a parameter yourself"
            )));
        }
    }
    let table = |pairs: &[(&str, toml::Value)]| -> toml::Value {
        toml::Value::Table(pairs.iter().map(|(k, v)| (k.to_string(), v.clone())).collect())
    };
    let s = |v: &str| toml::Value::String(v.into());
    let params: Vec<toml::Value> = BASE_PARAMETERS
        .iter()
        .map(|(name, unit)| {
            table(&[
                ("name", s(name)),
                ("unit", s(unit)),
                ("nominal", toml::Value::Float(0.0)),
                ("identify", toml::Value::Boolean(true)),
            ])
        })
        .collect();
    let fields = ["x", "y", "z", "rx", "ry", "rz"];
    let mut link = vec![("name", s(LINK)), ("type", s("frame"))];
    link.extend(fields.iter().zip(BASE_PARAMETERS).map(|(f, (p, _))| (*f, s(p))));
    let prepend = |doc: &mut toml::Table, key: &str, items: Vec<toml::Value>| {
        let old = match doc.remove(key) {
            Some(toml::Value::Array(a)) => a,
            _ => Vec::new(),
        };
        doc.insert(key.into(), toml::Value::Array(items.into_iter().chain(old).collect()));
    };
    prepend(&mut doc, "parameter", params);
    prepend(&mut doc, "link", vec![table(&link)]);
    // the chain's parameters the frame makes redundant are held; a machine that
    // chooses its model by prediction keeps doing so
    if let Some(toml::Value::Table(m)) = doc.get_mut("machine")
        && machine.identify != super::Selection::Auto
    {
        m.insert("identify".into(), s("structural"));
    }
    let text = format!(
        "# {} with a base frame link added by frame = \"fit\" (the tracker's coordinates)\n{}",
        machine.name,
        toml::to_string(&doc).map_err(|e| invalid(e.to_string()))?
    );
    Machine::from_toml(&text, &machine.source)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn compound5_gets_a_base_frame_and_keeps_its_chain() {
        let m =
            Machine::from_toml(include_str!("../../pipelines/machines/compound5.toml"), Path::new("compound5.toml"))
                .unwrap();
        assert!(!has_base_frame(&m));
        let f = with_base_frame(&m).unwrap();
        assert!(has_base_frame(&f) && f.identify == crate::machine::Selection::Structural);
        assert_eq!(f.links.len(), m.links.len() + 1);
        assert_eq!(f.params.len(), m.params.len() + 6);
        assert_eq!(
            f.links[1..].iter().map(|l| &l.name).collect::<Vec<_>>(),
            m.links.iter().map(|l| &l.name).collect::<Vec<_>>()
        );
        // its text is what a dataset keeps: it reads back to the same machine
        let again = Machine::from_toml(&f.text, Path::new("machine.toml")).unwrap();
        assert_eq!(again.params.len(), f.params.len());
        // a machine that has one is kept as it is
        assert_eq!(with_base_frame(&f).unwrap().text, f.text);
    }
}
