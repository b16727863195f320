//! `cinedome-operator serve`: the process that holds the state that outlives one-shot
//! commands. It subscribes to the target, density and scene keys, keeps the latest of
//! each ([`Latest`]), answers queries on those keys with it (late joiners and one-shot
//! commands ask), and re-resolves heading-relative hot spots when the subject turns.

use std::future::Future;
use std::sync::{Arc, Mutex};

use cinedome_wire::{DensityUpdate, Keys, Target, decode, encode};
use zenoh::Session;
use zenoh::bytes::Encoding;

use crate::edit;
use crate::error::{OperatorError, Result};
use crate::net;
use crate::state::{Latest, SceneState, scene_key};

/// Hold the swarm's state until `stop` resolves.
pub async fn serve(session: &Session, keys: &Keys, stop: impl Future<Output = ()>) -> Result<()> {
    let latest = Arc::new(Mutex::new(Latest::default()));
    let (target_key, density_key, scene_key) = (keys.target(), keys.density(), scene_key(keys));
    let sub_target = session.declare_subscriber(&target_key).await.map_err(OperatorError::zenoh)?;
    let sub_density =
        session.declare_subscriber(&density_key).await.map_err(OperatorError::zenoh)?;
    let sub_scene = session.declare_subscriber(&scene_key).await.map_err(OperatorError::zenoh)?;
    let q_target = session.declare_queryable(&target_key).await.map_err(OperatorError::zenoh)?;
    let q_density = session.declare_queryable(&density_key).await.map_err(OperatorError::zenoh)?;
    let q_scene = session.declare_queryable(&scene_key).await.map_err(OperatorError::zenoh)?;
    tracing::info!(prefix = keys.prefix(), "holding target, density and scene");
    tokio::pin!(stop);
    loop {
        tokio::select! {
            () = &mut stop => break,
            Ok(s) = sub_target.recv_async() => {
                match decode::<Target>(&s.payload().to_bytes()) {
                    Ok(t) => {
                        let refresh = {
                            let mut l = lock(&latest);
                            l.on_target(t);
                            l.refresh(net::now())
                        };
                        if let Some(next) = refresh {
                            tracing::info!(version = next.scene.version, heading_deg = next.heading.to_degrees(), "subject turned: re-resolving the density");
                            lock(&latest).on_scene(next.clone());
                            let d = edit::publish(session, keys, &next).await?;
                            lock(&latest).on_density(d);
                        }
                    }
                    Err(e) => tracing::warn!(error = %e, "ignoring a target that does not decode"),
                }
            }
            Ok(s) = sub_density.recv_async() => {
                match decode::<DensityUpdate>(&s.payload().to_bytes()) {
                    Ok(d) => { lock(&latest).on_density(d); }
                    Err(e) => tracing::warn!(error = %e, "ignoring a density that does not decode"),
                }
            }
            Ok(s) = sub_scene.recv_async() => {
                match SceneState::decode(&s.payload().to_bytes()) {
                    Ok(sc) => { lock(&latest).on_scene(sc); }
                    Err(e) => tracing::warn!(error = %e, "ignoring a scene that does not decode"),
                }
            }
            Ok(q) = q_target.recv_async() => {
                let bytes = lock(&latest).target.as_ref().map(encode);
                reply(&q, &target_key, bytes).await;
            }
            Ok(q) = q_density.recv_async() => {
                let bytes = lock(&latest).density.as_ref().map(encode);
                reply(&q, &density_key, bytes).await;
            }
            Ok(q) = q_scene.recv_async() => {
                let bytes = lock(&latest).scene.as_ref().map(SceneState::encode);
                reply(&q, &scene_key, bytes).await;
            }
        }
    }
    Ok(())
}

fn lock(l: &Mutex<Latest>) -> std::sync::MutexGuard<'_, Latest> {
    l.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Answer with the held value; with nothing held, an error reply saying so (so that the
/// asker knows a holder exists).
pub(crate) async fn reply(q: &zenoh::query::Query, key: &str, bytes: Option<Vec<u8>>) {
    let sent = match bytes {
        Some(b) => q.reply(key, b).encoding(Encoding::APPLICATION_JSON).await,
        None => q.reply_err("nothing held yet").await,
    };
    if let Err(e) = sent {
        tracing::warn!(%key, error = %e, "reply failed");
    }
}
