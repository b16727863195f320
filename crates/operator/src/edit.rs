//! One-shot edits of the scene (`hotspot …`, `shot NAME`): fetch the current state from
//! its holders, apply the edit, publish the new scene and its world density.
//!
//! Everything is validated before the session is touched: an invalid edit publishes
//! nothing.

use std::time::Duration;

use cinedome_wire::{DensityUpdate, Keys, Target};
use zenoh::Session;

use crate::error::Result;
use crate::net;
use crate::scene::{HotspotChange, HotspotSpec, Scene};
use crate::shots::Shot;
use crate::state::{SCENE_SCHEMA, SceneState, next_version, scene_key, target_heading};

/// One change to the scene.
#[derive(Debug, Clone, PartialEq)]
pub enum Edit {
    Add(HotspotSpec),
    Change(u32, HotspotChange),
    Remove(u32),
    Clear,
    Shot(Shot),
}

impl Edit {
    /// Check what can be checked without the current scene.
    pub fn validate(&self) -> Result<()> {
        match self {
            Edit::Add(spec) => spec.validate(),
            Edit::Shot(shot) => {
                let mut s = Scene::default();
                s.apply_shot(&shot.name, shot.floor, shot.hotspots.clone());
                s.validate()
            }
            Edit::Change(..) | Edit::Remove(_) | Edit::Clear => Ok(()),
        }
    }

    /// Apply to `scene`; returns the id of an added hot spot. On error the scene is
    /// unchanged.
    pub fn apply(&self, scene: &mut Scene) -> Result<Option<u32>> {
        match self {
            Edit::Add(spec) => scene.add(spec.clone()).map(Some),
            Edit::Change(id, c) => scene.change(*id, c).map(|()| None),
            Edit::Remove(id) => scene.remove(*id).map(|()| None),
            Edit::Clear => {
                scene.clear();
                Ok(None)
            }
            Edit::Shot(shot) => {
                scene.apply_shot(&shot.name, shot.floor, shot.hotspots.clone());
                Ok(None)
            }
        }
    }
}

/// What the holders answered.
#[derive(Debug, Clone, Default)]
pub struct Current {
    pub scene: Option<SceneState>,
    pub density: Option<DensityUpdate>,
    pub target: Option<Target>,
    /// Processes that answered the scene query (holders, even empty ones).
    pub scene_holders: usize,
}

/// Ask the holders for the current scene, density and target (the latest of each).
pub async fn fetch(session: &Session, keys: &Keys, timeout: Duration) -> Result<Current> {
    let (scenes, scene_holders) =
        net::query_counted(session, &scene_key(keys), timeout, SceneState::decode).await?;
    let densities = net::query_messages::<DensityUpdate>(session, &keys.density(), timeout).await?;
    let targets = net::query_messages::<Target>(session, &keys.target(), timeout).await?;
    Ok(Current {
        scene: scenes.into_iter().max_by_key(|s| s.scene.version),
        density: densities.into_iter().max_by_key(|d| d.version),
        target: targets.into_iter().max_by(|a, b| a.stamp.total_cmp(&b.stamp)),
        scene_holders,
    })
}

/// The scene state after `edit`, at time `now`: version above every one seen, a new
/// epoch, resolved at the subject's current heading (0 = east when unknown).
pub fn next_state(current: &Current, edit: &Edit, now: f64) -> Result<(SceneState, Option<u32>)> {
    let mut scene = current.scene.as_ref().map(|s| s.scene.clone()).unwrap_or_default();
    let id = edit.apply(&mut scene)?;
    scene.validate()?;
    scene.version = next_version(current.scene.as_ref(), current.density.as_ref(), now);
    let (heading, heading_rate) =
        current.target.as_ref().and_then(target_heading).unwrap_or((0.0, 0.0));
    if scene.follows_heading() && current.target.is_none() {
        tracing::warn!(
            "no target known: heading-relative hot spots are resolved for a subject heading east"
        );
    }
    Ok((
        SceneState { schema: SCENE_SCHEMA, stamp: now, epoch: now, heading, heading_rate, scene },
        id,
    ))
}

/// Publish a scene state and its density.
pub async fn publish(session: &Session, keys: &Keys, state: &SceneState) -> Result<DensityUpdate> {
    let density = state.density();
    net::put_bytes(session, &scene_key(keys), state.encode()).await?;
    net::put(session, &keys.density(), &density).await?;
    tracing::info!(
        version = density.version,
        hotspots = density.field.hotspots.len(),
        "published density"
    );
    Ok(density)
}

/// The whole one-shot edit: validate, fetch, apply, publish.
pub async fn run(
    session: &Session,
    keys: &Keys,
    edit: &Edit,
    timeout: Duration,
) -> Result<(SceneState, DensityUpdate, Option<u32>, bool)> {
    edit.validate()?;
    let current = fetch(session, keys, timeout).await?;
    let held = current.scene_holders > 0;
    if !held {
        tracing::warn!(
            "no scene holder answered: starting from the uniform density; run `cinedome-operator serve` so that the state outlives this command"
        );
    }
    let (state, id) = next_state(&current, edit, net::now())?;
    let density = publish(session, keys, &state).await?;
    Ok((state, density, id, held))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Frame;
    use crate::shots::ShotLibrary;

    fn spec(sigma: f64) -> HotspotSpec {
        HotspotSpec {
            id: 0,
            frame: Frame::Heading,
            polar: 0.8,
            azimuth: 0.0,
            polar_rate: 0.0,
            azimuth_rate: 0.0,
            sigma,
            amplitude: 10.0,
            a: 0.0,
            f: 0.0,
        }
    }

    #[test]
    fn edits_without_holders_start_uniform_with_a_clock_version() {
        let (state, id) = next_state(&Current::default(), &Edit::Add(spec(2.0)), 1000.0).unwrap();
        assert_eq!(id, Some(1));
        assert_eq!(state.scene.version, 1_000_000);
        assert_eq!(state.scene.hotspots.len(), 1);
    }

    #[test]
    fn edits_continue_the_held_version() {
        let (first, _) = next_state(&Current::default(), &Edit::Add(spec(2.0)), 1.0).unwrap();
        let current = Current { scene: Some(first.clone()), ..Default::default() };
        let (second, _) = next_state(&current, &Edit::Remove(1), 2.0).unwrap();
        assert_eq!(second.scene.version, first.scene.version + 1);
        assert!(second.scene.hotspots.is_empty());
        assert!(next_state(&current, &Edit::Remove(7), 2.0).is_err());
    }

    #[test]
    fn invalid_edits_are_caught_before_any_session() {
        assert!(Edit::Add(spec(0.0)).validate().unwrap_err().to_string().contains("sigma"));
        assert!(Edit::Add(spec(f64::NAN)).validate().is_err());
        let shot = ShotLibrary::shipped().unwrap().get("orbit").unwrap().clone();
        Edit::Shot(shot).validate().unwrap();
    }
}
