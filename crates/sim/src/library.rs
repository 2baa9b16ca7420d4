//! The built-in scenes, shipped as TOML files in `crates/sim/scenes/` (they double as examples
//! of the scene format).

use crate::scene::{Scene, SceneError};

const SCENES: &[(&str, &str)] = &[
    ("wall", include_str!("../scenes/wall.toml")),
    ("step-up", include_str!("../scenes/step-up.toml")),
    ("step-down", include_str!("../scenes/step-down.toml")),
    ("curb-up", include_str!("../scenes/curb-up.toml")),
    ("curb-down", include_str!("../scenes/curb-down.toml")),
    ("stairs-up", include_str!("../scenes/stairs-up.toml")),
    ("stairs-down", include_str!("../scenes/stairs-down.toml")),
    ("ramp", include_str!("../scenes/ramp.toml")),
    ("obstacle", include_str!("../scenes/obstacle.toml")),
    ("fig1-wall", include_str!("../scenes/fig1-wall.toml")),
    ("fig1-step", include_str!("../scenes/fig1-step.toml")),
    ("fig1-dropoff", include_str!("../scenes/fig1-dropoff.toml")),
    ("walk-curb-stairs", include_str!("../scenes/walk-curb-stairs.toml")),
];

/// Names of the built-in scenes, in a stable order.
pub fn names() -> impl Iterator<Item = &'static str> {
    SCENES.iter().map(|(n, _)| *n)
}

/// The TOML text of a built-in scene.
pub fn source(name: &str) -> Option<&'static str> {
    SCENES.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// A built-in scene by name.
pub fn builtin(name: &str) -> Result<Scene, SceneError> {
    let text = source(name).ok_or_else(|| SceneError {
        source_name: format!("builtin:{name}"),
        line: None,
        message: format!(
            "no built-in scene of that name (known: {})",
            names().collect::<Vec<_>>().join(", ")
        ),
    })?;
    Scene::from_toml(text, &format!("builtin:{name}"))
}

/// A built-in scene by name, or else a scene file by path.
pub fn load(name_or_path: &str) -> Result<Scene, SceneError> {
    if source(name_or_path).is_some() {
        builtin(name_or_path)
    } else if std::path::Path::new(name_or_path).exists() {
        Scene::from_file(std::path::Path::new(name_or_path))
    } else {
        builtin(name_or_path)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_builtin_parses_and_is_named_after_itself() {
        for n in super::names() {
            let s = super::builtin(n).unwrap();
            assert_eq!(s.name, n);
            assert!(!s.description.is_empty());
        }
        assert!(super::builtin("nope").unwrap_err().message.contains("curb-up"));
    }
}
