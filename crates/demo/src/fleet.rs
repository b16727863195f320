//! The vehicles, their MAVLink links and the agent tasks.
//!
//! Vehicle i: a `cinedome-sitl` PX4-like multicopter homed at its spawn point, sending to
//! the link's ephemeral `udpin:127.0.0.1:0` port (so no port is guessed); the link maps
//! its LOCAL_POSITION_NED into the world frame with the spawn offset. The demo keeps the
//! link handle for the whole run: an agent that stops commanding leaves the link's
//! watchdog in charge (zero velocity, then land), and a restarted agent gets a new
//! [`MavlinkVehicle`] on the same link.

use std::time::Duration;

use cinedome_agent::driver::{self, DriverError, DriverReport};
use cinedome_agent::vehicle_mav::MavlinkVehicle;
use cinedome_coverage::geometry::Vec3;
use cinedome_mav::{Counters, VehicleHandle};
use cinedome_sitl::{SimVehicleHandle, spawn_vehicle};
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;

use crate::config::DemoConfig;
use crate::{DemoError, Result};

/// One running agent task.
#[derive(Debug)]
struct RunningAgent {
    stop: CancellationToken,
    task: JoinHandle<std::result::Result<DriverReport, DriverError>>,
}

/// Vehicles, links and agents.
#[derive(Debug)]
pub struct Fleet {
    cfg: DemoConfig,
    hub: String,
    links: Vec<VehicleHandle>,
    sims: Vec<SimVehicleHandle>,
    agents: Vec<Option<RunningAgent>>,
    /// Reports of agents that stopped (dropouts included).
    pub reports: Vec<(u32, DriverReport)>,
}

impl Fleet {
    /// Start the vehicles and their links; agents connect their Zenoh sessions to `hub`.
    pub async fn start(cfg: &DemoConfig, hub: &str, shutdown: &CancellationToken) -> Result<Fleet> {
        let mut links = Vec::with_capacity(cfg.n);
        let mut sims = Vec::with_capacity(cfg.n);
        for i in 0..cfg.n {
            let link = cinedome_mav::Vehicle::connect(cfg.link(i), shutdown.child_token()).await?;
            let addr = link
                .local_addr()
                .ok_or_else(|| DemoError::Setup(format!("link {i} has no local address")))?;
            sims.push(spawn_vehicle(cfg.vehicle(i), addr, shutdown).await?);
            links.push(link);
        }
        tracing::info!(n = cfg.n, "simulated vehicles up");
        Ok(Fleet {
            cfg: cfg.clone(),
            hub: hub.to_owned(),
            links,
            sims,
            agents: (0..cfg.n).map(|_| None).collect(),
            reports: Vec::new(),
        })
    }

    /// Wait until every link hears its vehicle.
    pub async fn wait_connected(&self, timeout: Duration) -> Result<()> {
        for (i, link) in self.links.iter().enumerate() {
            match tokio::time::timeout(timeout, link.wait_connected()).await {
                Ok(Ok(_)) => {}
                Ok(Err(e)) => return Err(e.into()),
                Err(_) => {
                    return Err(DemoError::Setup(format!(
                        "vehicle {i} not heard within {timeout:?}"
                    )));
                }
            }
        }
        Ok(())
    }

    /// Start agent `i` (id i) on vehicle i.
    pub fn spawn_agent(&mut self, i: usize) -> Result<()> {
        let config = self.cfg.agent(&self.hub)?;
        let vehicle = MavlinkVehicle::new(self.links[i].clone(), self.cfg.takeoff_altitude);
        let stop = CancellationToken::new();
        let id = u32::try_from(i).map_err(|_| DemoError::Setup(format!("agent index {i}")))?;
        let task = tokio::spawn(driver::run(id, config, Box::new(vehicle), stop.clone()));
        self.agents[i] = Some(RunningAgent { stop, task });
        Ok(())
    }

    /// Stop agent `i` (its session closes, its liveliness token goes).
    pub async fn stop_agent(&mut self, i: usize) -> Result<()> {
        let Some(agent) = self.agents[i].take() else { return Ok(()) };
        agent.stop.cancel();
        match tokio::time::timeout(Duration::from_secs(10), agent.task).await {
            Ok(Ok(Ok(report))) => {
                self.reports.push((i as u32, report));
                Ok(())
            }
            Ok(Ok(Err(e))) => Err(e.into()),
            Ok(Err(e)) => Err(DemoError::Setup(format!("agent {i} task failed: {e}"))),
            Err(_) => Err(DemoError::Setup(format!("agent {i} did not stop within 10 s"))),
        }
    }

    /// Whether agent `i`'s task still runs (an agent that failed shows here).
    pub fn agent_running(&self, i: usize) -> bool {
        self.agents[i].as_ref().is_some_and(|a| !a.task.is_finished())
    }

    /// Stop every agent.
    pub async fn stop_all(&mut self) -> Result<()> {
        let mut first_error = None;
        for i in 0..self.agents.len() {
            if let Err(e) = self.stop_agent(i).await {
                tracing::warn!(agent = i, error = %e, "agent stopped with an error");
                first_error.get_or_insert(e);
            }
        }
        first_error.map_or(Ok(()), Err)
    }

    /// World positions of every vehicle from its link (None until known).
    pub fn positions(&self) -> Vec<Option<Vec3>> {
        self.links.iter().map(|l| l.telemetry().borrow().position_enu.map(Vec3::from)).collect()
    }

    /// The links' counters, summed.
    pub fn counters(&self) -> Counters {
        self.links.iter().map(VehicleHandle::counters).fold(Counters::default(), |mut a, c| {
            a.link_losses += c.link_losses;
            a.watchdog_zero += c.watchdog_zero;
            a.watchdog_actions += c.watchdog_actions;
            a.setpoints_non_finite += c.setpoints_non_finite;
            a
        })
    }

    /// Setpoints the simulated vehicles refused (a NaN or malformed one would count).
    pub fn sim_rejected_setpoints(&self) -> u64 {
        self.sims.iter().map(|s| s.status().state.counters.rejected_setpoints).sum()
    }

    /// Stop the simulated vehicles.
    pub async fn stop_vehicles(&self) {
        for s in &self.sims {
            s.kill().await;
        }
        for l in &self.links {
            l.shutdown();
        }
    }
}

#[cfg(test)]
#[path = "fleet_tests.rs"]
mod tests;
