//! Location estimators (MODEL.md §4). So far the subspace baselines of the paper's Fig. 3:
//! 2-D MUSIC and 2-D TLS-ESPRIT over (delay, angle) with 2-D forward–backward smoothing.
pub mod esprit;
pub mod music;
pub mod subspace;

pub use esprit::esprit;
pub use music::music;
pub use subspace::{SubspaceEstimate, SubspaceParams};

#[cfg(test)]
mod tests {
    use super::subspace::tests::{beam_x, noise};
    use super::*;
    use crate::c64;
    use crate::echo::tests::paper_cfg;
    use crate::echo::{echo, FrameConfig};
    use crate::error::CoreError;
    use crate::geometry::ArrayFrame;

    type Method = fn(
        &FrameConfig,
        &[c64],
        &[c64],
        usize,
        &SubspaceParams,
    ) -> Result<SubspaceEstimate, CoreError>;
    const METHODS: [(&str, Method); 2] = [("music", music), ("esprit", esprit)];

    fn pos_err(est: &SubspaceEstimate, q: nalgebra::Vector2<f64>) -> f64 {
        ((est.position[0] - q.x).powi(2) + (est.position[1] - q.y).powi(2)).sqrt()
    }

    #[test]
    fn single_noise_free_path_is_exact() {
        for (nt, nr) in [(8, 8), (4, 4)] {
            let cfg = paper_cfg(nt, nr);
            for (i, &(range, deg)) in [
                (5.0, 10.0),
                (12.3, 35.0),
                (27.0, 62.0),
                (50.0, 90.0),
                (33.3, 121.0),
                (18.0, 170.0),
                (44.0, 148.0),
            ]
            .iter()
            .enumerate()
            {
                let phi = f64::to_radians(deg);
                let x = beam_x(&cfg, phi + if i % 2 == 0 { 0.05 } else { -0.06 }, i as u64);
                let q = ArrayFrame::default().point(range, phi);
                let v = 12.5 - 3.0 * i as f64;
                let y = echo(&cfg, &x, &[q.x, q.y, v], &[c64::new(1e-3, -2e-3)]).unwrap();
                for (name, method) in METHODS {
                    let est = method(&cfg, &y, &x, 1, &SubspaceParams::default()).unwrap();
                    let e = pos_err(&est, q);
                    println!("{name} {nt}+{nr} d={range} deg={deg}: pos err {e:.3e}, speed err {:.3e}, gain {:?}", est.speed - v, est.gains);
                    assert!(
                        e <= 1e-6,
                        "{name} {nt}+{nr} range {range} angle {deg}: error {e}"
                    );
                    assert!(
                        (est.speed - v).abs() <= 1e-6,
                        "{name}: speed {} vs {v}",
                        est.speed
                    );
                }
            }
        }
    }
}
