//! What the identification may move: free, fixed and tied parameters, bounds, priors.

use nalgebra::DMatrix;
use pkcal_core::KindInfo;

use super::IdentError;

/// Bounds on one parameter, in its unit; enforced (the solver never leaves them).
#[derive(Debug, Clone, PartialEq)]
pub struct Bound {
    /// The parameter's name.
    pub name: String,
    /// The lowest value allowed.
    pub min: f64,
    /// The highest value allowed.
    pub max: f64,
}

/// A prior σ on one parameter (its unit): the fit adds the residual (θ − θ₀)/σ, θ₀ the
/// starting (prior) value, which regularises what the data see poorly.
#[derive(Debug, Clone, PartialEq)]
pub struct Prior {
    /// The parameter's name.
    pub name: String,
    /// Its prior standard deviation (> 0).
    pub sigma: f64,
}

/// Options of [`super::identify`].
#[derive(Debug, Clone, PartialEq)]
pub struct IdentOptions {
    /// The parameters the fit may move (`None`: all of the kind's).
    pub free: Option<Vec<String>>,
    /// Parameters held at their starting value (removed from `free`).
    pub fix: Vec<String>,
    /// Groups of free parameters that move together by the same amount (Klipper's one
    /// `delta_radius` is `radius_a`, `radius_b`, `radius_c` tied). Not boundable.
    pub tie: Vec<Vec<String>>,
    /// Enforced bounds.
    pub bounds: Vec<Bound>,
    /// Prior σ per parameter (a regularised fit).
    pub priors: Vec<Prior>,
    /// Singular values below `rank_tolerance` × the largest (of the column-scaled weighted
    /// Jacobian) count as unseen.
    pub rank_tolerance: f64,
    /// Levenberg–Marquardt's patience (evaluations = patience × (unknowns + 1)).
    pub patience: usize,
}

impl Default for IdentOptions {
    fn default() -> Self {
        Self {
            free: None,
            fix: Vec::new(),
            tie: Vec::new(),
            bounds: Vec::new(),
            priors: Vec::new(),
            rank_tolerance: 1e-8,
            patience: 100,
        }
    }
}

/// The unknowns of a fit: θ = θ₀ + Σⱼ tⱼ·uⱼ·typicalⱼ, u the solver's dimensionless
/// variables (one per free parameter or tied group).
#[derive(Debug, Clone)]
pub(super) struct Unknowns {
    /// Names of the unknowns (a tied group is `a+b+c`).
    pub names: Vec<String>,
    /// P × k: the parameter change of a unit change of each unknown (column j scaled by
    /// its typical error).
    pub map: DMatrix<f64>,
    /// The typical error of each unknown, its unit's scale.
    pub typical: Vec<f64>,
    /// Bounds on the unknown's own value u·typical + θ₀ (parameter units), if any.
    pub bounds: Vec<Option<(f64, f64)>>,
    /// Prior residual rows: (parameter index, σ).
    pub priors: Vec<(usize, f64)>,
}

fn index(info: &KindInfo, option: &'static str, name: &str) -> Result<usize, IdentError> {
    info.param_index(name).ok_or_else(|| IdentError::Option {
        option,
        reason: format!(
            "`{name}` is not a parameter of a {} machine (it has {})",
            info.name,
            info.params.iter().map(|p| p.name).collect::<Vec<_>>().join(", ")
        ),
    })
}

fn indices(info: &KindInfo, option: &'static str, names: &[String]) -> Result<Vec<usize>, IdentError> {
    names.iter().map(|n| index(info, option, n)).collect()
}

impl IdentOptions {
    /// The unknowns these options give for kind `info`, starting from `theta0`.
    pub(super) fn resolve(&self, info: &KindInfo, theta0: &[f64]) -> Result<Unknowns, IdentError> {
        let p = info.params.len();
        let mut free: Vec<usize> = match &self.free {
            Some(names) => indices(info, "free", names)?,
            None => (0..p).collect(),
        };
        let fixed = indices(info, "fix", &self.fix)?;
        free.retain(|i| !fixed.contains(i));
        free.dedup();
        let groups = self.groups(info, &free)?;
        let mut u = Unknowns {
            names: Vec::new(),
            map: DMatrix::zeros(p, groups.len()),
            typical: Vec::new(),
            bounds: vec![None; groups.len()],
            priors: Vec::new(),
        };
        for (j, g) in groups.iter().enumerate() {
            let typical = info.params[g[0]].typical;
            u.names.push(
                g.iter()
                    .map(|&i| info.params[i].name)
                    .collect::<Vec<_>>()
                    .join("+"),
            );
            u.typical.push(typical);
            for &i in g {
                u.map[(i, j)] = typical;
            }
        }
        self.resolve_bounds(info, theta0, &groups, &mut u)?;
        self.resolve_priors(info, &free, &mut u)?;
        Ok(u)
    }

    /// The free parameters grouped: each tie group once, then every other one alone.
    fn groups(&self, info: &KindInfo, free: &[usize]) -> Result<Vec<Vec<usize>>, IdentError> {
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for names in &self.tie {
            let g = indices(info, "tie", names)?;
            if let Some(i) = g
                .iter()
                .find(|i| !free.contains(i) || groups.iter().flatten().any(|k| k == *i))
            {
                return Err(IdentError::Option {
                    option: "tie",
                    reason: format!("`{}` is not free or is tied twice", info.params[*i].name),
                });
            }
            groups.push(g);
        }
        let tied: Vec<usize> = groups.iter().flatten().copied().collect();
        groups.extend(free.iter().filter(|i| !tied.contains(i)).map(|&i| vec![i]));
        Ok(groups)
    }

    fn resolve_bounds(
        &self,
        info: &KindInfo,
        theta0: &[f64],
        groups: &[Vec<usize>],
        u: &mut Unknowns,
    ) -> Result<(), IdentError> {
        for b in &self.bounds {
            let i = index(info, "bounds", &b.name)?;
            let bad = |reason: String| IdentError::Option {
                option: "bounds",
                reason,
            };
            let j = groups.iter().position(|g| g == &[i]).ok_or_else(|| {
                bad(format!(
                    "`{}` is fixed or tied; only a free parameter is bounded",
                    b.name
                ))
            })?;
            if !(b.min < b.max && b.min <= theta0[i] && theta0[i] <= b.max) {
                return Err(bad(format!(
                    "`{}`: [{}, {}] must be an interval holding the starting value {}",
                    b.name, b.min, b.max, theta0[i]
                )));
            }
            u.bounds[j] = Some((b.min, b.max));
        }
        Ok(())
    }

    fn resolve_priors(&self, info: &KindInfo, free: &[usize], u: &mut Unknowns) -> Result<(), IdentError> {
        for prior in &self.priors {
            let i = index(info, "prior", &prior.name)?;
            if !(prior.sigma > 0.0 && prior.sigma.is_finite()) {
                return Err(IdentError::Option {
                    option: "prior",
                    reason: format!("`{}`: σ = {} must be > 0", prior.name, prior.sigma),
                });
            }
            if free.contains(&i) {
                u.priors.push((i, prior.sigma));
            }
        }
        Ok(())
    }
}
