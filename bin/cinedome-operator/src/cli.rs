//! The command line: clap definitions and their conversion into the library's types.
//! Every value is parsed and validated here, before any session is opened.

use std::path::PathBuf;

use cinedome_coverage::geometry::Vec3;
use cinedome_operator::parse;
use cinedome_operator::runner::TargetOptions;
use cinedome_operator::scene::{Frame, HotspotChange, HotspotSpec};
use cinedome_operator::trajectory::Trajectory;
use cinedome_operator::waypoints::WaypointPath;
use cinedome_wire::CommandKind;
use clap::{Args, Parser, Subcommand, ValueEnum};

/// The operator's console of a cinedome swarm: set the subject's motion and the hot
/// spots; command the swarm as a whole; watch and record it.
#[derive(Debug, Parser)]
#[command(name = "cinedome-operator", version)]
pub struct Cli {
    /// Swarm name (keys under cinedome/<swarm>/).
    #[arg(long, default_value = "default", global = true)]
    pub swarm: String,
    /// Zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(short = 'e', long = "connect", global = true)]
    pub connect: Vec<String>,
    /// Zenoh endpoint to listen on (repeatable).
    #[arg(short = 'l', long = "listen", global = true)]
    pub listen: Vec<String>,
    /// Keep Zenoh multicast scouting on (off by default: explicit endpoints).
    #[arg(long, global = true)]
    pub scouting: bool,
    /// How long to wait for state holders to answer a query (s).
    #[arg(long, default_value = "1.0", value_parser = seconds, global = true)]
    pub query_timeout: f64,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Hold the state that outlives one-shot commands (target, density, scene) and
    /// answer late joiners' queries; re-resolve heading-relative hot spots as the
    /// subject turns. Runs until Ctrl-C.
    Serve,
    /// Publish the subject's trajectory and its short prediction (until Ctrl-C or --duration).
    Target(TargetArgs),
    /// Edit the hot spots of the density.
    #[command(subcommand)]
    Hotspot(HotspotCommand),
    /// Apply a shot preset (configs/shots/*.toml), or list them with --list.
    Shot(ShotArgs),
    /// Command the swarm: start | hold | land | return, acknowledged by each agent.
    Swarm(SwarmArgs),
    /// Live view of the swarm; --json --once prints one snapshot.
    Status(StatusArgs),
    /// Record everything on the swarm's keys into an MCAP file (until Ctrl-C or --duration).
    Record(RecordArgs),
    /// Summarize a recording as JSON, or publish it again with --publish.
    Replay(ReplayArgs),
}

#[derive(Debug, Args)]
pub struct TargetArgs {
    #[command(subcommand)]
    pub path: TrajectoryCommand,
    /// Publications per second.
    #[arg(long, default_value = "10", value_parser = positive_rate, global = true)]
    pub rate: f64,
    /// Prediction horizon (s).
    #[arg(long, default_value = "2", value_parser = seconds, global = true)]
    pub horizon: f64,
    /// Prediction step (s).
    #[arg(long, default_value = "0.2", value_parser = seconds, global = true)]
    pub step: f64,
    /// Dome radius to announce to the agents (m); default: the agents keep their own.
    #[arg(long, value_parser = metres, global = true)]
    pub dome_radius: Option<f64>,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long, value_parser = seconds, global = true)]
    pub duration: Option<f64>,
}

#[derive(Debug, Subcommand)]
pub enum TrajectoryCommand {
    /// Standing still at X,Y,Z (world ENU, m).
    Fixed {
        #[arg(value_parser = |s: &str| parse::point("position", s), allow_hyphen_values = true)]
        position: Vec3,
    },
    /// A horizontal circle.
    Circle {
        #[arg(long, value_parser = |s: &str| parse::point("center", s), allow_hyphen_values = true)]
        center: Vec3,
        #[arg(long, value_parser = |s: &str| parse::positive("radius", s))]
        radius: f64,
        /// Seconds per turn.
        #[arg(long, value_parser = |s: &str| parse::positive("period", s))]
        period: f64,
        #[arg(long)]
        clockwise: bool,
    },
    /// A straight line from --from to --to at --speed, then holding (or --bounce).
    Line {
        #[arg(long, value_parser = |s: &str| parse::point("from", s), allow_hyphen_values = true)]
        from: Vec3,
        #[arg(long, value_parser = |s: &str| parse::point("to", s), allow_hyphen_values = true)]
        to: Vec3,
        #[arg(long, value_parser = |s: &str| parse::positive("speed", s))]
        speed: f64,
        #[arg(long)]
        bounce: bool,
    },
    /// Relay a MAVLink tracker carried by the subject (GLOBAL_POSITION_INT), predicted
    /// at constant velocity.
    Mavlink {
        /// MAVLink connection, e.g. udpin:127.0.0.1:14550.
        #[arg(long, value_parser = |s: &str| cinedome_operator::relay::connection(s))]
        connection: cinedome_mav::address::Address,
        /// World ENU origin LAT,LON,ALT (degrees, degrees, m AMSL), as the agents'.
        #[arg(long, value_parser = |s: &str| cinedome_operator::relay::origin(s), allow_hyphen_values = true)]
        origin: cinedome_mav::Geodetic,
        /// Only fixes from this MAVLink system id.
        #[arg(long)]
        sysid: Option<u8>,
    },
    /// Timestamped waypoints from a TOML or CSV file (t,x,y,z).
    Waypoints {
        file: PathBuf,
        /// Start over after the last waypoint.
        #[arg(long)]
        repeat: bool,
    },
}

/// Hot-spot values shared by add and move. Angles: degrees, or radians with `rad`.
#[derive(Debug, Args, Default)]
pub struct HotspotValues {
    /// Angles relative to the world (azimuth from east) or to the subject's heading
    /// (azimuth 0 = ahead, +90 = its left).
    #[arg(long, value_parser = |s: &str| s.parse::<Frame>())]
    pub frame: Option<Frame>,
    /// Polar angle from overhead, 0..90 (degrees, or e.g. 0.7rad).
    #[arg(long, value_parser = |s: &str| parse::angle("polar", s), allow_hyphen_values = true)]
    pub polar: Option<f64>,
    /// Azimuth (degrees, or e.g. 0.7rad).
    #[arg(long, value_parser = |s: &str| parse::angle("azimuth", s), allow_hyphen_values = true)]
    pub azimuth: Option<f64>,
    /// Motion of the centre: polar rate (degrees/s, or rad/s with `rad`).
    #[arg(long, value_parser = |s: &str| parse::angle("polar-rate", s), allow_hyphen_values = true)]
    pub polar_rate: Option<f64>,
    /// Motion of the centre: azimuth rate (degrees/s, or rad/s with `rad`).
    #[arg(long, value_parser = |s: &str| parse::angle("azimuth-rate", s), allow_hyphen_values = true)]
    pub azimuth_rate: Option<f64>,
    /// Width σ (m of geodesic distance on the dome), > 0.
    #[arg(long, value_parser = |s: &str| parse::positive("sigma", s), allow_hyphen_values = true)]
    pub sigma: Option<f64>,
    /// Constant amplitude A, > 0.
    #[arg(long, value_parser = |s: &str| parse::positive("amplitude", s), allow_hyphen_values = true)]
    pub amplitude: Option<f64>,
    /// Pulsing A(t) = (a+1) + a sin(2πft), given as a,f (a ≥ 0, f in Hz ≥ 0).
    #[arg(long, value_parser = pulse, allow_hyphen_values = true)]
    pub pulse: Option<(f64, f64)>,
}

#[derive(Debug, Subcommand)]
pub enum HotspotCommand {
    /// Add a hot spot (--polar, --azimuth and --sigma required).
    Add(HotspotValues),
    /// Change some values of hot spot ID.
    Move {
        id: u32,
        #[command(flatten)]
        values: HotspotValues,
    },
    /// Remove hot spot ID.
    Remove { id: u32 },
    /// Print the current scene.
    List {
        #[arg(long)]
        json: bool,
    },
    /// Remove every hot spot (uniform density).
    Clear,
}

#[derive(Debug, Args)]
pub struct ShotArgs {
    /// Shot name (file stem in the shots directory).
    #[arg(required_unless_present = "list")]
    pub name: Option<String>,
    /// Directory of user shot files, added to the shipped ones.
    #[arg(long)]
    pub shots_dir: Option<PathBuf>,
    /// List the known shots.
    #[arg(long)]
    pub list: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SwarmVerb {
    Start,
    Hold,
    Land,
    Return,
}

impl From<SwarmVerb> for CommandKind {
    fn from(v: SwarmVerb) -> Self {
        match v {
            SwarmVerb::Start => CommandKind::Start,
            SwarmVerb::Hold => CommandKind::Hold,
            SwarmVerb::Land => CommandKind::Land,
            SwarmVerb::Return => CommandKind::Return,
        }
    }
}

#[derive(Debug, Args)]
pub struct SwarmArgs {
    pub verb: SwarmVerb,
    /// Only this agent.
    #[arg(long)]
    pub id: Option<u32>,
    /// How long to wait for acks (s).
    #[arg(long, default_value = "3", value_parser = seconds)]
    pub timeout: f64,
}

#[derive(Debug, Args)]
pub struct StatusArgs {
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Print one snapshot and exit.
    #[arg(long)]
    pub once: bool,
    /// Listening time before the (first) snapshot (s).
    #[arg(long, default_value = "1.5", value_parser = seconds)]
    pub wait: f64,
    /// Refresh period of the live view (s).
    #[arg(long, default_value = "1", value_parser = seconds)]
    pub interval: f64,
    /// An agent silent for longer than this is flagged stale (s).
    #[arg(long, default_value = "2", value_parser = seconds)]
    pub stale_after: f64,
}

#[derive(Debug, Args)]
pub struct RecordArgs {
    /// Output file (MCAP).
    pub file: PathBuf,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long, value_parser = seconds)]
    pub duration: Option<f64>,
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// A recording made by `record`.
    pub file: PathBuf,
    /// Publish the recording again on the swarm's keys (with its timing).
    #[arg(long)]
    pub publish: bool,
    /// Also write DIR/summary.json, DIR/metrics.csv and the E_S/E_CVT plot (metrics.svg/png).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Sampling period of metrics.csv and the plot (s).
    #[arg(long, default_value = "0.5", value_parser = seconds)]
    pub dt: f64,
    /// Replay speed factor for --publish.
    #[arg(long, default_value = "1", value_parser = |s: &str| parse::positive("speed", s))]
    pub speed: f64,
}

/// Longest duration accepted (s): about 30 years.
const MAX_SECONDS: f64 = 1e9;

fn seconds(s: &str) -> Result<f64, String> {
    let v = parse::positive("seconds", s).map_err(|e| e.to_string())?;
    if v > MAX_SECONDS {
        return Err(format!("invalid seconds: {v} is more than {MAX_SECONDS:e}"));
    }
    Ok(v)
}

fn metres(s: &str) -> Result<f64, String> {
    parse::positive("metres", s).map_err(|e| e.to_string())
}

fn positive_rate(s: &str) -> Result<f64, String> {
    parse::positive("rate", s).map_err(|e| e.to_string())
}

fn pulse(s: &str) -> Result<(f64, f64), String> {
    let (a, f) = s.split_once(',').ok_or_else(|| format!("invalid pulse: {s:?} is not a,f"))?;
    let a = parse::non_negative("pulse a", a).map_err(|e| e.to_string())?;
    let f = parse::non_negative("pulse f", f).map_err(|e| e.to_string())?;
    Ok((a, f))
}

/// Where the target comes from.
#[derive(Debug, Clone)]
pub enum TargetSource {
    Trajectory(Trajectory),
    Relay {
        connection: cinedome_mav::address::Address,
        origin: cinedome_mav::Geodetic,
        sysid: Option<u8>,
    },
}

impl TargetArgs {
    /// The target's source (validated; waypoint files are read here).
    pub fn source(&self) -> cinedome_operator::Result<TargetSource> {
        if let TrajectoryCommand::Mavlink { connection, origin, sysid } = &self.path {
            return Ok(TargetSource::Relay {
                connection: connection.clone(),
                origin: *origin,
                sysid: *sysid,
            });
        }
        self.trajectory().map(TargetSource::Trajectory)
    }

    /// The trajectory (validated; waypoint files are read here).
    pub fn trajectory(&self) -> cinedome_operator::Result<Trajectory> {
        let t = match &self.path {
            TrajectoryCommand::Mavlink { .. } => {
                return Err(cinedome_operator::OperatorError::invalid(
                    "target",
                    "a MAVLink relay is not a trajectory",
                ));
            }
            TrajectoryCommand::Fixed { position } => Trajectory::Fixed { position: *position },
            TrajectoryCommand::Circle { center, radius, period, clockwise } => Trajectory::Circle {
                center: *center,
                radius: *radius,
                period: *period,
                clockwise: *clockwise,
            },
            TrajectoryCommand::Line { from, to, speed, bounce } => {
                Trajectory::Line { from: *from, to: *to, speed: *speed, bounce: *bounce }
            }
            TrajectoryCommand::Waypoints { file, repeat } => {
                let mut p = WaypointPath::load(file)?;
                p.repeat |= *repeat;
                Trajectory::Waypoints(p)
            }
        };
        t.validate()?;
        Ok(t)
    }

    /// The publication options (validated).
    pub fn options(&self) -> cinedome_operator::Result<TargetOptions> {
        let o = TargetOptions {
            rate: self.rate,
            horizon: self.horizon,
            step: self.step,
            radius: self.dome_radius,
        };
        o.validate()?;
        Ok(o)
    }
}

impl HotspotValues {
    /// A new hot spot: polar, azimuth and sigma are required; frame defaults to world.
    pub fn spec(&self) -> cinedome_operator::Result<HotspotSpec> {
        let need = |v: Option<f64>, name: &str| {
            v.ok_or_else(|| {
                cinedome_operator::OperatorError::invalid(name, format!("--{name} is required"))
            })
        };
        let (a, f) = self.pulse.unwrap_or((0.0, 0.0));
        let spec = HotspotSpec {
            id: 0,
            frame: self.frame.unwrap_or_default(),
            polar: need(self.polar, "polar")?,
            azimuth: need(self.azimuth, "azimuth")?,
            polar_rate: self.polar_rate.unwrap_or(0.0),
            azimuth_rate: self.azimuth_rate.unwrap_or(0.0),
            sigma: need(self.sigma, "sigma")?,
            amplitude: self.amplitude.unwrap_or(1.0),
            a,
            f,
        };
        spec.validate()?;
        Ok(spec)
    }

    /// The fields given, as a change.
    pub fn change(&self) -> HotspotChange {
        HotspotChange {
            frame: self.frame,
            polar: self.polar,
            azimuth: self.azimuth,
            polar_rate: self.polar_rate,
            azimuth_rate: self.azimuth_rate,
            sigma: self.sigma,
            amplitude: self.amplitude,
            a: self.pulse.map(|p| p.0),
            f: self.pulse.map(|p| p.1),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(std::iter::once("cinedome-operator").chain(args.iter().copied()))
    }

    #[test]
    fn hotspot_add_in_degrees_and_radians() {
        let cli = parse(&[
            "hotspot",
            "add",
            "--polar",
            "45",
            "--azimuth",
            "-45",
            "--sigma",
            "2.2",
            "--amplitude",
            "10",
            "--frame",
            "heading",
            "--azimuth-rate",
            "0.1rad",
            "--pulse",
            "2,0.5",
        ])
        .unwrap();
        let Command::Hotspot(HotspotCommand::Add(v)) = cli.command else {
            panic!("not hotspot add")
        };
        let s = v.spec().unwrap();
        assert!((s.polar - PI / 4.0).abs() < 1e-15 && (s.azimuth + PI / 4.0).abs() < 1e-15);
        assert!((s.azimuth_rate - 0.1).abs() < 1e-15);
        assert_eq!(s.frame, Frame::Heading);
        assert!((s.a - 2.0).abs() < 1e-15 && (s.f - 0.5).abs() < 1e-15);
    }

    #[test]
    fn bad_values_are_refused_naming_them() {
        for (args, name) in [
            (vec!["hotspot", "add", "--polar", "45", "--azimuth", "0", "--sigma", "0"], "sigma"),
            (vec!["hotspot", "add", "--polar", "45", "--azimuth", "0", "--sigma", "-1"], "sigma"),
            (vec!["hotspot", "add", "--polar", "NaN", "--azimuth", "0", "--sigma", "1"], "polar"),
            (vec!["hotspot", "add", "--polar", "45", "--azimuth", "x", "--sigma", "1"], "azimuth"),
            (vec!["hotspot", "move", "1", "--amplitude", "0"], "amplitude"),
            (
                vec![
                    "hotspot",
                    "add",
                    "--polar",
                    "45",
                    "--azimuth",
                    "0",
                    "--sigma",
                    "1",
                    "--pulse",
                    "-1,2",
                ],
                "pulse a",
            ),
            (
                vec!["target", "circle", "--center", "0,0", "--radius", "3", "--period", "10"],
                "center",
            ),
            (
                vec!["target", "circle", "--center", "0,0,0", "--radius", "0", "--period", "10"],
                "radius",
            ),
            (vec!["target", "fixed", "1,inf,0"], "position"),
            (vec!["target", "--rate", "0", "fixed", "0,0,0"], "rate"),
            (vec!["target", "--duration", "1e300", "fixed", "0,0,0"], "seconds"),
            (vec!["swarm", "start", "--timeout", "0"], "seconds"),
            (
                vec![
                    "hotspot",
                    "add",
                    "--polar",
                    "45",
                    "--azimuth",
                    "0",
                    "--sigma",
                    "1",
                    "--frame",
                    "up",
                ],
                "frame",
            ),
        ] {
            let e = parse(&args).unwrap_err().to_string();
            assert!(e.contains(name), "{args:?}: {e}");
        }
    }

    #[test]
    fn out_of_range_polar_and_missing_values_are_refused_after_parsing() {
        let cli =
            parse(&["hotspot", "add", "--polar", "120", "--azimuth", "0", "--sigma", "1"]).unwrap();
        let Command::Hotspot(HotspotCommand::Add(v)) = cli.command else {
            panic!("not hotspot add")
        };
        assert!(v.spec().unwrap_err().to_string().contains("polar"));
        let cli = parse(&["hotspot", "add", "--polar", "20", "--azimuth", "0"]).unwrap();
        let Command::Hotspot(HotspotCommand::Add(v)) = cli.command else {
            panic!("not hotspot add")
        };
        assert!(v.spec().unwrap_err().to_string().contains("--sigma is required"));
    }

    #[test]
    fn target_circle_and_options() {
        let cli = parse(&[
            "--swarm",
            "s1",
            "-e",
            "tcp/127.0.0.1:7447",
            "target",
            "circle",
            "--center",
            "-1,2,0",
            "--radius",
            "5",
            "--period",
            "30",
            "--horizon",
            "1",
            "--step",
            "0.25",
        ])
        .unwrap();
        assert_eq!(cli.swarm, "s1");
        assert_eq!(cli.connect, vec!["tcp/127.0.0.1:7447".to_string()]);
        let Command::Target(t) = cli.command else { panic!("not target") };
        let traj = t.trajectory().unwrap();
        assert!((traj.sample(0.0).position - Vec3::new(4.0, 2.0, 0.0)).norm() < 1e-12);
        assert!((t.options().unwrap().step - 0.25).abs() < 1e-15);
    }

    #[test]
    fn malformed_waypoint_file_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("wp.csv");
        std::fs::write(&f, "0,0,0,0\n1,1,x,1\n").unwrap();
        let cli = parse(&["target", "waypoints", f.to_str().unwrap()]).unwrap();
        let Command::Target(t) = cli.command else { panic!("not target") };
        let e = t.trajectory().unwrap_err().to_string();
        assert!(e.contains("wp.csv") && e.contains("not a number"), "{e}");
    }

    #[test]
    fn mavlink_relay_arguments() {
        let cli = parse(&[
            "target",
            "mavlink",
            "--connection",
            "udpin:127.0.0.1:14550",
            "--origin",
            "47.39,-8.54,488",
            "--sysid",
            "7",
        ])
        .unwrap();
        let Command::Target(t) = cli.command else { panic!("not target") };
        let TargetSource::Relay { origin, sysid, .. } = t.source().unwrap() else {
            panic!("not a relay")
        };
        assert!((origin.lon_deg + 8.54).abs() < 1e-12);
        assert_eq!(sysid, Some(7));
        let e = parse(&[
            "target",
            "mavlink",
            "--connection",
            "udpin:127.0.0.1:1",
            "--origin",
            "95,0,0",
        ])
        .unwrap_err();
        assert!(e.to_string().contains("latitude"), "{e}");
    }

    #[test]
    fn swarm_verbs() {
        let cli = parse(&["swarm", "land", "--id", "3", "--timeout", "0.5"]).unwrap();
        let Command::Swarm(s) = cli.command else { panic!("not swarm") };
        assert_eq!(CommandKind::from(s.verb), CommandKind::Land);
        assert_eq!(s.id, Some(3));
        assert!(parse(&["swarm", "fly"]).is_err());
    }
}
