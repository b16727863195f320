//! The separation filter alone: single integrators on virtual time.

use super::*;

const MAX: f64 = 3.0;
const PERIOD: f64 = 0.1;

fn cfg() -> SeparationConfig {
    SeparationConfig::default()
}

fn live(id: u32, position: Vec3) -> Obstacle {
    Obstacle { id, position, ghost: false }
}

/// A small deterministic generator (no dependency): uniform in [0, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 =
            self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn vec(&mut self, r: f64) -> Vec3 {
        Vec3::new(self.range(-r, r), self.range(-r, r), self.range(-r, r))
    }
}

/// Agents that each command `toward(i, positions)`, filtered by [`avoid`] against the exact
/// current positions of all the others, moved as single integrators. Returns the smallest
/// pairwise distance seen after the start.
fn fly(
    positions: &mut [Vec3],
    steps: usize,
    period: f64,
    toward: &dyn Fn(usize, &[Vec3]) -> Vec3,
) -> f64 {
    let c = cfg();
    let mut closest = f64::INFINITY;
    for _ in 0..steps {
        let obstacles: Vec<Obstacle> =
            positions.iter().enumerate().map(|(j, x)| live(j as u32, *x)).collect();
        let velocities: Vec<Vec3> = positions
            .iter()
            .enumerate()
            .map(|(i, x)| {
                let others: Vec<Obstacle> =
                    obstacles.iter().filter(|o| o.id != i as u32).copied().collect();
                let a = avoid(i as u32, x, toward(i, positions), &others, &c, MAX, period);
                assert!(
                    a.velocity.iter().all(|v| v.is_finite()) && a.velocity.norm() <= MAX + 1e-9
                );
                a.velocity
            })
            .collect();
        for (x, v) in positions.iter_mut().zip(&velocities) {
            *x += v * period;
        }
        for i in 0..positions.len() {
            for j in i + 1..positions.len() {
                closest = closest.min((positions[i] - positions[j]).norm());
            }
        }
    }
    closest
}

#[test]
fn two_drones_flying_head_on_at_full_speed_stop_at_the_minimum_distance() {
    let d_min = cfg().min_distance;
    for (period, offset) in [(0.1, 0.0), (0.05, 0.0), (0.02, 0.0), (0.1, 0.4), (0.25, 0.0)] {
        // Each one's coverage command points straight at the other at full speed.
        let mut xs = [Vec3::new(-5.0, offset, 10.0), Vec3::new(5.0, -offset, 10.0)];
        let toward = |i: usize, xs: &[Vec3]| (xs[1 - i] - xs[i]).normalize() * MAX;
        let closest = fly(&mut xs, 200, period, &toward);
        assert!(closest >= d_min - 1e-9, "T = {period}, offset {offset}: came to {closest} m");
        assert!(closest < d_min + 0.05, "T = {period}: never pressed ({closest} m), not a test");
    }
}

#[test]
fn a_pile_up_of_many_drones_never_breaks_the_minimum_distance() {
    let d_min = cfg().min_distance;
    let mut rng = Lcg(7);
    // 20 drones at least d_min apart in a 12 m box, all commanded at full speed to the origin.
    let mut xs: Vec<Vec3> = Vec::new();
    while xs.len() < 20 {
        let x = rng.vec(6.0) + Vec3::new(0.0, 0.0, 10.0);
        if xs.iter().all(|y| (x - y).norm() >= d_min + 0.01) {
            xs.push(x);
        }
    }
    let goal = Vec3::new(0.0, 0.0, 10.0);
    let toward = |i: usize, xs: &[Vec3]| {
        let d = goal - xs[i];
        if d.norm() > 1e-9 { d.normalize() * MAX } else { Vec3::zeros() }
    };
    let closest = fly(&mut xs, 300, PERIOD, &toward);
    assert!(closest >= d_min - 1e-9, "came to {closest} m");
    assert!(closest < d_min + 0.1, "never pressed ({closest} m)");
}

#[test]
fn a_ghost_is_not_approached_below_the_minimum_distance() {
    let c = cfg();
    let ghost = Obstacle { id: 9, position: Vec3::new(0.0, 0.0, 10.0), ghost: true };
    let mut x = Vec3::new(-6.0, 0.3, 10.0);
    let mut closest = f64::INFINITY;
    for _ in 0..200 {
        let a = avoid(1, &x, Vec3::new(MAX, 0.0, 0.0), &[ghost], &c, MAX, PERIOD);
        x += a.velocity * PERIOD;
        closest = closest.min((x - ghost.position).norm());
    }
    assert!(closest >= c.min_distance - 1e-9 && closest < c.min_distance + 0.1, "{closest}");
    // It slides around the ghost rather than stopping dead behind it.
    assert!(x.x > 0.0, "still behind the ghost at {x:?}");
}

#[test]
fn beyond_the_influence_distance_the_command_is_untouched() {
    let c = cfg();
    let x = Vec3::new(1.0, 2.0, 8.0);
    let far = [
        live(2, x + Vec3::new(c.influence_distance, 0.0, 0.0)),
        live(3, x + Vec3::new(0.0, -7.0, 1.0)),
        Obstacle { id: 4, position: x + Vec3::new(0.0, 0.0, 50.0), ghost: true },
        live(5, Vec3::new(f64::NAN, 0.0, 0.0)),
    ];
    for coverage in
        [Vec3::new(0.3, -2.9, 0.1), Vec3::new(1e-17, 0.0, 0.0), Vec3::new(9.0, 0.0, 0.0)]
    {
        let a = avoid(1, &x, coverage, &far, &c, MAX, PERIOD);
        assert_eq!(a.velocity, coverage);
        assert_eq!((a.near, a.inside, a.nearest), (0, 0, None));
    }
}

#[test]
fn inside_the_minimum_distance_the_drone_moves_away_whatever_coverage_asks() {
    let c = cfg();
    let x = Vec3::new(0.0, 0.0, 10.0);
    let other = live(2, Vec3::new(1.0, 0.0, 10.0)); // 1 m east of us
    let push = c.repulsion_speed;
    // Straight at it, at it and sideways, away from it, nothing.
    for coverage in [
        Vec3::new(MAX, 0.0, 0.0),
        Vec3::new(2.0, 2.0, 0.0),
        Vec3::new(-MAX, 0.0, 0.0),
        Vec3::zeros(),
    ] {
        let a = avoid(1, &x, coverage, &[other], &c, MAX, PERIOD);
        let away = -a.velocity.x;
        assert!(away >= push - 1e-9, "{coverage:?} gave {:?}", a.velocity);
        assert!(a.velocity.norm() <= MAX + 1e-12);
        assert_eq!((a.near, a.inside), (1, 1));
        assert_eq!(a.nearest.map(|n| n.id), Some(2));
    }
    // The sideways part of the coverage command survives.
    let a = avoid(1, &x, Vec3::new(2.0, 2.0, 0.0), &[other], &c, MAX, PERIOD);
    assert!(a.velocity.y > 1.0, "{:?}", a.velocity);
}

#[test]
fn coincident_positions_give_finite_opposite_commands() {
    let c = cfg();
    let x = Vec3::new(3.0, -1.0, 7.0);
    let a1 = avoid(1, &x, Vec3::zeros(), &[live(2, x)], &c, MAX, PERIOD);
    let a2 = avoid(2, &x, Vec3::zeros(), &[live(1, x)], &c, MAX, PERIOD);
    for a in [a1, a2] {
        assert!(a.velocity.iter().all(|v| v.is_finite()) && a.velocity.norm() > 1.0, "{a:?}");
        assert_eq!(a.velocity.z, 0.0, "horizontal: no drone in another's downwash");
    }
    assert!(a1.velocity.x > 0.0 && a2.velocity.x < 0.0, "{a1:?} {a2:?}");
    // Several at the same point, a ghost among them, and a non-finite coverage command.
    let crowd = [live(5, x), Obstacle { id: 0, position: x, ghost: true }, live(7, x)];
    let a = avoid(3, &x, Vec3::new(f64::NAN, 1.0, 0.0), &crowd, &c, MAX, PERIOD);
    assert!(a.velocity.iter().all(|v| v.is_finite()) && a.velocity.norm() <= MAX + 1e-12);
    assert_eq!(a.inside, 3);
}

#[test]
fn the_barrier_is_continuous_and_grows_toward_the_minimum_distance() {
    let c = cfg();
    assert_eq!(barrier(c.influence_distance, &c, 2.0), 0.0);
    assert!(barrier(c.influence_distance - 1e-6, &c, 2.0) < 1e-9);
    assert_eq!(barrier(c.min_distance, &c, 2.0), 2.0);
    assert_eq!(barrier(0.0, &c, 2.0), 2.0);
    let mut last = 0.0;
    for k in 0..=100 {
        let d =
            c.influence_distance - (c.influence_distance - c.min_distance) * f64::from(k) / 100.0;
        let s = barrier(d, &c, 2.0);
        assert!(s >= last, "s({d}) = {s} < {last}");
        last = s;
    }
    // α keeps 2αT ≤ 1 at any rate.
    for period in [1.0, 0.25, 0.1, 0.001] {
        assert!(2.0 * approach_gain(&c, MAX, period) * period <= 1.0 + 1e-12);
    }
}

#[test]
fn random_inputs_give_finite_commands_that_meet_every_feasible_constraint() {
    let c = cfg();
    let mut rng = Lcg(42);
    let alpha = approach_gain(&c, MAX, PERIOD);
    for case in 0..2_000 {
        let x = rng.vec(5.0);
        let n = 1 + case % 6;
        let obstacles: Vec<Obstacle> = (0..n)
            .map(|k| {
                let position = match rng.next() {
                    p if p < 0.1 => x,
                    p if p < 0.2 => x + rng.vec(1e-7),
                    _ => x + rng.vec(3.5),
                };
                Obstacle { id: 10 + k as u32, position, ghost: rng.next() < 0.3 }
            })
            .collect();
        let coverage = rng.vec(if case % 10 == 0 { 1e6 } else { 4.0 });
        let a = avoid(1, &x, coverage, &obstacles, &c, MAX, PERIOD);
        let v = a.velocity;
        if a.near == 0 {
            assert_eq!(v, coverage, "case {case}: untouched (the limits come after)");
            continue;
        }
        assert!(v.iter().all(|c| c.is_finite()) && v.norm() <= MAX + 1e-9, "case {case}: {v:?}");
        if a.inside == 0 {
            for o in &obstacles {
                let r = x - o.position;
                let d = r.norm();
                if d < c.influence_distance {
                    let approach = -v.dot(&(r / d));
                    let allowed = alpha * (d - c.min_distance);
                    assert!(approach <= allowed + 1e-7, "case {case}: {approach} > {allowed}");
                }
            }
        }
    }
}
