//! Batches of frames (docs/model.md §4, §7 *Interruptible batches*): [`locate_batch`] runs one
//! estimator over T frames in parallel (rayon), and [`Method`] is the one registry of the
//! estimators — the Python method names come from [`Method::ALL`].
use super::als_gn::{GnParams, Region};
use super::init::{InitParams, MAX_PATHS};
use super::subspace::{Baseline, SubspaceEstimate, SubspaceParams};
use crate::c64;
use crate::cancel::Cancel;
use crate::echo::FrameConfig;
use crate::error::CoreError;
use rayon::prelude::*;

/// The location estimators.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Algorithm 1 ([`super::locate_proposed`]).
    Proposed,
    /// 2-D MUSIC ([`super::MUSIC`]).
    Music,
    /// 2-D TLS-ESPRIT ([`super::ESPRIT`]).
    Esprit,
}

impl Method {
    /// Every estimator, in the order the figures show them.
    pub const ALL: [Method; 3] = [Method::Proposed, Method::Music, Method::Esprit];

    /// The estimator's name, as Python spells it.
    pub fn name(self) -> &'static str {
        match self {
            Method::Proposed => "proposed",
            Method::Music => "music",
            Method::Esprit => "esprit",
        }
    }

    /// The estimator called `name`, or an error naming `method` and listing the valid names.
    pub fn from_name(name: &str) -> Result<Method, CoreError> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == name)
            .ok_or_else(|| {
                let valid: Vec<&str> = Method::ALL.iter().map(|m| m.name()).collect();
                CoreError::invalid(
                    "method",
                    format!("unknown method {name:?}; valid: {}", valid.join(", ")),
                )
            })
    }

    /// The subspace baselines' single-frame estimator (None for Algorithm 1).
    fn subspace(self) -> Option<&'static Baseline> {
        match self {
            Method::Proposed => None,
            Method::Music => Some(&super::MUSIC),
            Method::Esprit => Some(&super::ESPRIT),
        }
    }
}

/// T frames of one frame configuration: the echoes `y` (T, N_c, M, N_R) and transmit blocks
/// `x` (T, N_c, M, N_T), flattened row-major, and optional priors (T, 3) = (x, y, v).
#[derive(Debug, Clone, Copy)]
pub struct Frames<'a> {
    pub cfg: &'a FrameConfig,
    pub y: &'a [c64],
    pub x: &'a [c64],
    /// Tried by Algorithm 1 as a first start (the baselines ignore them).
    pub priors: Option<&'a [f64]>,
}

impl<'a> Frames<'a> {
    pub fn new(
        cfg: &'a FrameConfig,
        y: &'a [c64],
        x: &'a [c64],
        priors: Option<&'a [f64]>,
    ) -> Self {
        Frames { cfg, y, x, priors }
    }

    /// The number of frames T; an error unless `y`, `x` and `priors` hold the same T.
    pub fn count(&self) -> Result<usize, CoreError> {
        let (rows, xl) = (self.cfg.rows(), self.cfg.x_len());
        let t = self.y.len() / rows.max(1);
        if self.y.len() != t * rows {
            return Err(CoreError::shape(
                "y",
                format!("T × {rows} elements"),
                format!("{} elements", self.y.len()),
            ));
        }
        if self.x.len() != t * xl {
            return Err(CoreError::shape(
                "x",
                format!("{t} × {xl} elements"),
                format!("{} elements", self.x.len()),
            ));
        }
        if let Some(p) = self.priors {
            if p.len() != 3 * t {
                return Err(CoreError::shape(
                    "priors",
                    format!("[{t}, 3]"),
                    format!("{} elements", p.len()),
                ));
            }
        }
        Ok(t)
    }

    /// Frame `i`: its (y, x).
    pub fn frame(&self, i: usize) -> (&[c64], &[c64]) {
        let (rows, xl) = (self.cfg.rows(), self.cfg.x_len());
        (
            &self.y[i * rows..(i + 1) * rows],
            &self.x[i * xl..(i + 1) * xl],
        )
    }
}

/// The settings of a batch; `Default` gives the Python defaults (no initialiser).
#[derive(Debug, Clone, PartialEq)]
pub struct BatchParams {
    /// K, the IDR paths (the subspace baselines look for K + 1 paths, the DR first).
    pub n_paths: usize,
    /// Algorithm 1's initialiser; its search region is also the region the fit is confined to
    /// (docs/model.md §4 step 2). Required for [`Method::Proposed`], unused by the baselines.
    pub init: Option<InitParams>,
    /// N_ite, Algorithm 1's most Gauss–Newton iterations. Default 200.
    pub max_iter: usize,
    /// Algorithm 1's relative cost tolerance. Default 1e-12.
    pub tol: f64,
    /// The baselines' smoothing ([`SubspaceParams::smoothing`]).
    pub smoothing: Option<bool>,
    /// σ² of the detection test (docs/model.md §4, *Honest output*); None skips the test.
    pub noise_variance: Option<f64>,
}

impl Default for BatchParams {
    fn default() -> Self {
        BatchParams {
            n_paths: 0,
            init: None,
            max_iter: 200,
            tol: 1e-12,
            smoothing: None,
            noise_variance: None,
        }
    }
}

impl BatchParams {
    /// Algorithm 1's fit settings: confined to the initialiser's search region, the scene's UE
    /// region, with IDR excess lengths up to the initialiser's `extra_length`.
    pub fn gn(&self, ip: &InitParams) -> GnParams {
        GnParams {
            max_iter: self.max_iter,
            tol: self.tol,
            max_excess_length: ip.extra_length,
            region: Some(Region {
                d_min: ip.d_min,
                d_max: ip.d_max,
                angle_min: ip.angle_min,
                angle_max: ip.angle_max,
            }),
            ..GnParams::default()
        }
    }

    /// The baselines' settings.
    pub fn subspace(&self) -> SubspaceParams {
        SubspaceParams {
            smoothing: self.smoothing,
            noise_variance: self.noise_variance,
            ..SubspaceParams::default()
        }
    }
}

/// The estimates of T frames, row-major, under the field names of Python's `LocationBatch`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Estimates {
    /// (T, 2) Q̂_UE (m).
    pub position: Vec<f64>,
    /// (T,) v̂_UE (m/s).
    pub speed: Vec<f64>,
    /// (T,) θ̂_0 (rad) of the baselines, which estimate it; None for Algorithm 1, whose θ̂_0
    /// follows from Q̂ by eq. (37).
    pub aoa: Option<Vec<f64>>,
    /// (T, K + 1) ĥ, the DR first; 0 for a path not found.
    pub gains: Vec<c64>,
    /// (T, K) θ̂_k of the IDR paths (rad); NaN for a path not found.
    pub idr_angles: Vec<f64>,
    /// (T, K) L̂_k of the IDR paths (m); NaN for a path not found.
    pub idr_lengths: Vec<f64>,
    /// (T,) Gauss–Newton iterations (0 for the baselines).
    pub iterations: Vec<u64>,
    /// (T,) the verdict of docs/model.md §4, *Honest output*.
    pub converged: Vec<bool>,
    /// (T,) why the estimate stopped, or why it is not `converged`.
    pub reason: Vec<String>,
    /// (T,) ‖y − F(p̂) ĥ‖² (NaN for the baselines, which minimise no cost).
    pub cost: Vec<f64>,
}

/// Runs `method` on every frame in parallel; checks `cancel` before each frame and stops with
/// [`CoreError::Interrupted`] once it is set. Frames are independent: the result of a frame does
/// not depend on the others or on the thread count.
pub fn locate_batch(
    frames: &Frames<'_>,
    method: Method,
    params: &BatchParams,
    cancel: &Cancel,
) -> Result<Estimates, CoreError> {
    let t = frames.count()?;
    let k = params.n_paths;
    if k > MAX_PATHS {
        return Err(CoreError::invalid(
            "n_paths",
            format!("at most {MAX_PATHS} paths, got {k}"),
        ));
    }
    if let Some(v) = params.noise_variance {
        if !(v.is_finite() && v >= 0.0) {
            return Err(CoreError::invalid(
                "noise_variance",
                format!("must be finite and >= 0, got {v}"),
            ));
        }
    }
    let mut out = Estimates {
        position: Vec::with_capacity(2 * t),
        gains: Vec::with_capacity((k + 1) * t),
        idr_angles: Vec::with_capacity(k * t),
        idr_lengths: Vec::with_capacity(k * t),
        ..Estimates::default()
    };
    match method.subspace() {
        None => {
            let ip = params.init.as_ref().ok_or_else(|| {
                CoreError::invalid("init", "method 'proposed' needs the initialiser settings")
            })?;
            // The fits poll the batch's token too: a single long fit stops on Ctrl-C.
            let gn = GnParams {
                cancel: cancel.clone(),
                ..params.gn(ip)
            };
            gn.validate()?;
            if frames
                .y
                .iter()
                .any(|z| !(z.re.is_finite() && z.im.is_finite()))
            {
                return Err(CoreError::invalid("y", "contains NaN or inf"));
            }
            let fits: Vec<_> = (0..t)
                .into_par_iter()
                .map(|i| {
                    cancel.check()?;
                    super::locate_proposed(frames, i, k, ip, &gn, params.noise_variance)
                })
                .collect::<Result<_, CoreError>>()?;
            for (fit, converged, reason) in fits {
                let p = |j: usize| fit.p.get(j).copied().unwrap_or(f64::NAN);
                out.position.extend([p(0), p(1)]);
                out.speed.push(p(2));
                out.gains
                    .extend((0..=k).map(|j| fit.h.get(j).copied().unwrap_or_default()));
                out.idr_angles.extend((0..k).map(|j| p(3 + j)));
                out.idr_lengths.extend((0..k).map(|j| p(3 + k + j)));
                out.iterations.push(fit.iterations as u64);
                out.converged.push(converged);
                out.reason.push(reason);
                out.cost.push(fit.cost);
            }
        }
        Some(run) => {
            let sp = params.subspace();
            let est: Vec<SubspaceEstimate> = (0..t)
                .into_par_iter()
                .map(|i| {
                    cancel.check()?;
                    let (y, x) = frames.frame(i);
                    run.estimate(frames.cfg, y, x, k + 1, &sp)
                })
                .collect::<Result<_, CoreError>>()?;
            let mut aoa = Vec::with_capacity(t);
            for e in est {
                let path = |j: usize| e.paths.get(j).copied().unwrap_or((f64::NAN, f64::NAN));
                out.position.extend(e.position);
                out.speed.push(e.speed);
                aoa.push(e.aoa);
                out.gains
                    .extend((0..=k).map(|j| e.gains.get(j).copied().unwrap_or_default()));
                out.idr_angles.extend((1..=k).map(|j| path(j).1));
                out.idr_lengths.extend((1..=k).map(|j| path(j).0));
                out.iterations.push(0);
                out.converged.push(e.converged);
                out.reason.push(e.reason);
                out.cost.push(f64::NAN);
            }
            out.aoa = Some(aoa);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::echo::echo;
    use crate::testing::{beam_x, paper_cfg, paper_init};

    /// Three frames of one UE with two buildings (UE at 20 m, 50°), each with its own beam.
    fn frames(cfg: &FrameConfig) -> (Vec<c64>, Vec<c64>) {
        let q = cfg.frame.point(20.0, 50f64.to_radians());
        let p = [
            q.x,
            q.y,
            7.5,
            100f64.to_radians(),
            140f64.to_radians(),
            95.0,
            150.0,
        ];
        let h = [
            c64::cis(0.3) / 1600.0,
            c64::cis(2.1) / 9025.0,
            c64::cis(-1.2) / 22500.0,
        ];
        let (mut y, mut x) = (Vec::new(), Vec::new());
        for (i, deg) in [47.0, 53.0, 55.0].into_iter().enumerate() {
            let xi = beam_x(cfg, f64::to_radians(deg), i as u64);
            y.extend(echo(cfg, &xi, &p, &h).unwrap());
            x.extend(xi);
        }
        (y, x)
    }

    #[test]
    fn the_registry_names_every_method_once() {
        for m in Method::ALL {
            assert_eq!(Method::from_name(m.name()), Ok(m));
        }
        let e = Method::from_name("MUSIC").unwrap_err();
        assert_eq!(e.argument(), "method");
        assert!(
            e.to_string().ends_with("valid: proposed, music, esprit"),
            "{e}"
        );
    }

    #[test]
    fn a_batch_is_its_frames_one_by_one() {
        let cfg = paper_cfg(8, 8);
        let (y, x) = frames(&cfg);
        let priors = [13.0, 15.0, 7.0, 12.5, 15.5, 8.0, 12.0, 16.0, 6.0];
        let fr = Frames::new(&cfg, &y, &x, Some(&priors));
        let params = BatchParams {
            n_paths: 2,
            init: Some(paper_init()),
            max_iter: 50,
            noise_variance: Some(1e-20),
            ..BatchParams::default()
        };
        let (rows, xl) = (cfg.rows(), cfg.x_len());
        for method in Method::ALL {
            let e = locate_batch(&fr, method, &params, &Cancel::new()).unwrap();
            assert_eq!(e.position.len(), 6);
            assert_eq!((e.gains.len(), e.idr_angles.len(), e.cost.len()), (9, 6, 3));
            for i in 0..3 {
                let (yi, xi) = (&y[i * rows..(i + 1) * rows], &x[i * xl..(i + 1) * xl]);
                let (pos, speed) = (&e.position[2 * i..2 * i + 2], e.speed[i]);
                match method.subspace() {
                    None => {
                        let ip = params.init.as_ref().unwrap();
                        let one = Frames::new(&cfg, yi, xi, Some(&priors[3 * i..3 * i + 3]));
                        let (f, conv, reason) = super::super::locate_proposed(
                            &one,
                            0,
                            2,
                            ip,
                            &params.gn(ip),
                            params.noise_variance,
                        )
                        .unwrap();
                        assert_eq!((pos, speed), (&f.p[..2], f.p[2]));
                        assert_eq!(&e.idr_lengths[2 * i..2 * i + 2], &f.p[5..7]);
                        assert_eq!(&e.gains[3 * i..3 * i + 3], &f.h[..]);
                        assert_eq!((e.converged[i], &e.reason[i]), (conv, &reason));
                        assert_eq!(e.cost[i], f.cost);
                        assert_eq!(e.iterations[i], f.iterations as u64);
                        assert!(e.aoa.is_none());
                    }
                    Some(run) => {
                        let s = run.estimate(&cfg, yi, xi, 3, &params.subspace()).unwrap();
                        assert_eq!((pos, speed), (&s.position[..], s.speed));
                        assert_eq!(e.aoa.as_ref().unwrap()[i], s.aoa);
                        assert_eq!(e.idr_lengths[2 * i], s.paths[1].0);
                        assert_eq!(e.idr_angles[2 * i + 1], s.paths[2].1);
                        assert!(e.cost[i].is_nan() && e.iterations[i] == 0);
                    }
                }
                assert!(
                    e.converged[i],
                    "{} frame {i}: {}",
                    method.name(),
                    e.reason[i]
                );
            }
        }
    }

    #[test]
    fn bad_batches_name_the_argument() {
        let cfg = paper_cfg(4, 4);
        let (y, x) = frames(&cfg);
        let fr = Frames::new(&cfg, &y, &x, None);
        let ok = BatchParams {
            n_paths: 2,
            init: Some(InitParams::default()),
            ..BatchParams::default()
        };
        let arg = |fr: &Frames<'_>, m: Method, p: &BatchParams| {
            locate_batch(fr, m, p, &Cancel::new())
                .unwrap_err()
                .argument()
        };
        let short = Frames { x: &x[1..], ..fr };
        assert_eq!(arg(&short, Method::Music, &ok), "x");
        let priors = [1.0; 4];
        let bad_priors = Frames {
            priors: Some(&priors),
            ..fr
        };
        assert_eq!(arg(&bad_priors, Method::Proposed, &ok), "priors");
        let no_init = BatchParams {
            init: None,
            ..ok.clone()
        };
        assert_eq!(arg(&fr, Method::Proposed, &no_init), "init");
        assert!(locate_batch(&fr, Method::Esprit, &no_init, &Cancel::new()).is_ok());
        let many = BatchParams {
            n_paths: MAX_PATHS + 1,
            ..ok.clone()
        };
        assert_eq!(arg(&fr, Method::Music, &many), "n_paths");
        let bad_noise = BatchParams {
            noise_variance: Some(-1.0),
            ..ok.clone()
        };
        assert_eq!(arg(&fr, Method::Esprit, &bad_noise), "noise_variance");
        let mut nan_y = y.clone();
        nan_y[7] = c64::new(f64::NAN, 0.0);
        assert_eq!(arg(&Frames { y: &nan_y, ..fr }, Method::Proposed, &ok), "y");
        let cancelled = Cancel::new();
        cancelled.cancel();
        for m in Method::ALL {
            assert_eq!(
                locate_batch(&fr, m, &ok, &cancelled),
                Err(CoreError::Interrupted)
            );
        }
    }
}
