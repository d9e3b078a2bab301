//! The force-closure test against an independent formulation written here: the origin strictly
//! inside the convex hull of the primitive wrenches, by enumerating the hull's facets (every
//! plane through three wrenches with all others on one side), with torques about the object
//! frame's origin scaled by the object's radius (the library uses the contacts' centroid).

mod common;

use common::peanut;
use grasp_planner::{force_closure_3, Boundary, Contact, Friction};
use proptest::prelude::*;

/// The signed distance from the origin to the nearest hull facet (positive inside), or `None`
/// when the hull is flat (no interior).
fn hull_margin(contacts: &[Contact], mu: f64, length: f64) -> Option<f64> {
    let phi = mu.atan();
    let mut w = Vec::new();
    for c in contacts {
        for a in [c.normal_rad - phi, c.normal_rad + phi] {
            let f = [a.cos(), a.sin()];
            let p = c.position_m;
            w.push([f[0], f[1], (p[0] * f[1] - p[1] * f[0]) / length]);
        }
    }
    let mut margin: Option<f64> = None;
    for i in 0..w.len() {
        for j in (i + 1)..w.len() {
            for k in (j + 1)..w.len() {
                let u = [w[j][0] - w[i][0], w[j][1] - w[i][1], w[j][2] - w[i][2]];
                let v = [w[k][0] - w[i][0], w[k][1] - w[i][1], w[k][2] - w[i][2]];
                let n = [
                    u[1] * v[2] - u[2] * v[1],
                    u[2] * v[0] - u[0] * v[2],
                    u[0] * v[1] - u[1] * v[0],
                ];
                let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                if len < 1e-9 {
                    continue;
                }
                let n = [n[0] / len, n[1] / len, n[2] / len];
                let off = n[0] * w[i][0] + n[1] * w[i][1] + n[2] * w[i][2];
                let sides: Vec<f64> = w
                    .iter()
                    .map(|p| n[0] * p[0] + n[1] * p[1] + n[2] * p[2] - off)
                    .collect();
                if sides.iter().all(|&s| s.abs() <= 1e-9) {
                    // Every wrench in one plane: the hull is flat.
                    return None;
                }
                let d = if sides.iter().all(|&s| s <= 1e-9) {
                    off
                } else if sides.iter().all(|&s| s >= -1e-9) {
                    -off
                } else {
                    continue;
                };
                margin = Some(margin.map_or(d, |m: f64| m.min(d)));
            }
        }
    }
    margin
}

/// The independent verdict: `Some(true/false)` when clear, `None` within `tol` of the boundary.
fn independent(contacts: &[Contact], mu: f64, length: f64, tol: f64) -> Option<bool> {
    match hull_margin(contacts, mu, length) {
        None => Some(false),
        Some(m) if m > tol => Some(true),
        Some(m) if m < -tol => Some(false),
        Some(_) => None,
    }
}

struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

fn shapes() -> Vec<(&'static str, Boundary)> {
    let star: Vec<[f64; 2]> = (0..14)
        .map(|i| {
            let a = std::f64::consts::PI * i as f64 / 7.0;
            let r = if i % 2 == 0 { 2.0 } else { 1.1 };
            [r * a.cos() + 0.3, r * a.sin() - 0.2]
        })
        .collect();
    let hexagon: Vec<[f64; 2]> = (0..6)
        .map(|i| {
            let a = std::f64::consts::PI * i as f64 / 3.0 + 0.1;
            [1.5 * a.cos(), a.sin()]
        })
        .collect();
    vec![
        ("ellipse", Boundary::ellipse(1.0, 3.0, 40).expect("ellipse")),
        (
            "hexagon",
            Boundary::from_polygon(&hexagon, 48).expect("hexagon"),
        ),
        ("peanut", peanut(50)),
        ("star", Boundary::from_polygon(&star, 70).expect("star")),
        (
            "square",
            Boundary::from_polygon(&[[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]], 32)
                .expect("sq"),
        ),
    ]
}

#[test]
fn agrees_with_the_hull_formulation_on_random_triples() {
    let mut rng = Lcg(0x5eed);
    let mus = [0.0, 0.1, 0.3, 0.6, 1.0];
    let (mut compared, mut skipped, mut closure, mut degenerate) = (0usize, 0usize, 0usize, 0usize);
    for (name, b) in shapes() {
        for &mu in &mus {
            let f = Friction::new(mu).expect("mu");
            for _ in 0..600 {
                let idx = [rng.below(b.len()), rng.below(b.len()), rng.below(b.len())];
                let cs = idx.map(|i| b.contact(i).expect("in range"));
                let lib = force_closure_3(&cs, &f);
                match independent(&cs, mu, b.radius_m(), 1e-9) {
                    None => {
                        // On the boundary up to rounding (an exactly degenerate triple, e.g. mu = 0
                        // or contacts on parallel edges): never force closure.
                        let m = hull_margin(&cs, mu, b.radius_m()).unwrap_or(0.0);
                        if m.abs() < 1e-12 {
                            assert!(!lib, "{name} mu {mu} triple {idx:?} on the boundary");
                            degenerate += 1;
                        } else {
                            skipped += 1;
                        }
                    }
                    Some(v) => {
                        assert_eq!(lib, v, "{name} mu {mu} triple {idx:?}");
                        compared += 1;
                        closure += usize::from(v);
                    }
                }
            }
        }
    }
    eprintln!(
        "compared {compared} triples ({closure} force closure), {degenerate} exactly on the \
         boundary (not closure), {skipped} skipped within 1e-9 of it"
    );
    assert!(compared >= 10_000, "compared {compared}, skipped {skipped}");
    assert!(
        skipped * 100 < compared,
        "too many near-boundary triples: {skipped}"
    );
    assert!(
        closure * 10 > compared && closure * 10 < 9 * compared,
        "{closure} of {compared}"
    );
}

#[test]
fn degenerate_cases_agree() {
    use std::f64::consts::PI;
    let c = |x: f64, y: f64, t: f64| Contact {
        position_m: [x, y],
        normal_rad: t,
    };
    let f0 = Friction::new(0.0).expect("mu");
    let f5 = Friction::new(0.5).expect("mu");
    let phi = 0.5f64.atan();
    let cases: Vec<(&str, [Contact; 3], &Friction, f64, bool)> = vec![
        ("coincident points", [c(1.0, 0.0, PI); 3], &f5, 0.5, false),
        (
            "two coincident, antipodal third",
            [c(1.0, 0.0, PI), c(1.0, 0.0, PI), c(-1.0, 0.0, 0.0)],
            &f5,
            0.5,
            true,
        ),
        (
            "parallel normals, one side",
            [
                c(0.0, 0.0, PI / 2.0),
                c(1.0, 0.0, PI / 2.0),
                c(2.0, 0.0, PI / 2.0),
            ],
            &f5,
            0.5,
            false,
        ),
        (
            "mu = 0, normals concurrent",
            [
                c(1.0, 0.0, PI),
                c(-0.5, 0.866, -PI / 3.0),
                c(-0.5, -0.866, PI / 3.0),
            ],
            &f0,
            0.0,
            false,
        ),
        (
            "mu = 0, square",
            [c(0.0, 0.5, 0.0), c(1.0, 0.3, PI), c(0.5, 0.0, PI / 2.0)],
            &f0,
            0.0,
            false,
        ),
        (
            "collinear contacts, antipodal normals",
            [c(-1.0, 0.0, 0.0), c(0.0, 0.0, PI), c(1.0, 0.0, PI)],
            &f5,
            0.5,
            true,
        ),
        (
            "collinear contacts, normals on the line edge",
            [
                c(-1.0, 0.0, phi),
                c(0.0, 0.0, PI / 2.0),
                c(1.0, 0.0, PI - phi),
            ],
            &f5,
            0.5,
            false,
        ),
        (
            "opposite parallel faces, offset",
            [
                c(0.0, 0.0, PI / 2.0),
                c(0.2, 0.0, PI / 2.0),
                c(5.0, 1.0, -PI / 2.0),
            ],
            &f5,
            0.5,
            false,
        ),
        (
            "opposite parallel faces, facing",
            [
                c(0.0, 0.0, PI / 2.0),
                c(1.0, 0.0, PI / 2.0),
                c(0.5, 1.0, -PI / 2.0),
            ],
            &f5,
            0.5,
            true,
        ),
    ];
    for (name, cs, f, mu, expected) in cases {
        assert_eq!(force_closure_3(&cs, f), expected, "{name}");
        let hull = independent(&cs, mu, 1.0, 1e-9);
        // Exactly degenerate cases sit on the boundary (margin 0): never strictly inside.
        assert_ne!(hull, Some(!expected), "{name}: hull says {hull:?}");
        // Order and frame do not matter.
        let moved = cs.map(|k| {
            c(
                k.position_m[1] * 2.0 - 7.0,
                -k.position_m[0] * 2.0 + 3.0,
                k.normal_rad - PI / 2.0,
            )
        });
        assert_eq!(force_closure_3(&moved, f), expected, "{name} moved");
        assert_eq!(
            force_closure_3(&[cs[2], cs[0], cs[1]], f),
            expected,
            "{name} permuted"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]
    #[test]
    fn random_contacts_agree(
        pts in proptest::collection::vec((-2.0f64..2.0, -2.0f64..2.0, -3.2f64..3.2), 3),
        mu in 0.0f64..1.2,
    ) {
        let cs = [0, 1, 2].map(|i| Contact { position_m: [pts[i].0, pts[i].1], normal_rad: pts[i].2 });
        let f = Friction::new(mu).expect("mu");
        if let Some(v) = independent(&cs, mu, 2.0, 1e-9) {
            prop_assert_eq!(force_closure_3(&cs, &f), v);
        }
    }
}
