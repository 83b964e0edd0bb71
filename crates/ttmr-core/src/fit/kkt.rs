//! The constrained Gauss–Newton system of the multiple-shooting fit, solved in its structure.
//!
//! The KKT matrix couples each segment's start state only with its own residuals, its own
//! continuity constraint and the previous segment's one, so with the segment states and the
//! multipliers interleaved (s₀, ν₀, s₁, ν₁, …) it is a band matrix of half-width ≈ 2n, bordered
//! by the p parameters' rows and columns. A band LU with partial pivoting and the Schur
//! complement on the parameters solve it in O(segments · n³ + p³) instead of the dense
//! O((segments · 2n)³): for 30 segments of a four-caster trailer that is ~10⁵ flops instead of
//! ~10⁸.

use nalgebra::{DMatrix, DVector};

use super::Evaluation;

/// A square matrix in band storage with room for the fill of partial pivoting (the layout of
/// LAPACK's gbtrf, by rows): row i holds columns i − w ..= i + 2w, w the half-width.
struct Band {
    size: usize,
    width: usize,
    data: Vec<f64>,
}

impl Band {
    fn zeros(size: usize, width: usize) -> Self {
        Band {
            size,
            width,
            data: vec![0.0; size * (3 * width + 1)],
        }
    }

    /// The storage index of entry (`row`, `column`), |column − row| within the band.
    fn at(&self, row: usize, column: usize) -> usize {
        row * (3 * self.width + 1) + column + self.width - row
    }

    /// The LU factors with partial pivoting (rows interchanged as the elimination goes, as in
    /// LAPACK's gbtf2); None when a pivot is zero or not finite (the matrix is singular).
    fn factor(mut self) -> Option<BandLu> {
        let (size, width) = (self.size, self.width);
        let mut pivots = Vec::with_capacity(size);
        for k in 0..size {
            let last = (k + width).min(size - 1);
            let right = (k + 2 * width).min(size - 1);
            let mut pivot_row = k;
            let mut largest = self.data[self.at(k, k)].abs();
            for i in k + 1..=last {
                let v = self.data[self.at(i, k)].abs();
                if v > largest {
                    largest = v;
                    pivot_row = i;
                }
            }
            if !(largest > 0.0 && largest.is_finite()) {
                return None;
            }
            pivots.push(pivot_row);
            if pivot_row != k {
                for c in k..=right {
                    let (a, b) = (self.at(k, c), self.at(pivot_row, c));
                    self.data.swap(a, b);
                }
            }
            let pivot = self.data[self.at(k, k)];
            for i in k + 1..=last {
                let lower = self.at(i, k);
                let l = self.data[lower] / pivot;
                self.data[lower] = l;
                if l != 0.0 {
                    for c in k + 1..=right {
                        let (target, source) = (self.at(i, c), self.at(k, c));
                        self.data[target] -= l * self.data[source];
                    }
                }
            }
        }
        Some(BandLu { band: self, pivots })
    }
}

/// The band LU factors: unit lower L (half-width w) and U (upper half-width 2w), with the row
/// interchanges.
struct BandLu {
    band: Band,
    pivots: Vec<usize>,
}

impl BandLu {
    /// Overwrites `b` with the solution x of A x = b.
    fn solve(&self, b: &mut [f64]) {
        let Band { size, width, .. } = self.band;
        let data = &self.band.data;
        for k in 0..size {
            b.swap(k, self.pivots[k]);
            let last = (k + width).min(size - 1);
            for i in k + 1..=last {
                b[i] -= data[self.band.at(i, k)] * b[k];
            }
        }
        for k in (0..size).rev() {
            let right = (k + 2 * width).min(size - 1);
            let mut s = b[k];
            for c in k + 1..=right {
                s -= data[self.band.at(k, c)] * b[c];
            }
            b[k] = s / data[self.band.at(k, k)];
        }
    }
}

/// The constrained Gauss–Newton step with Marquardt's damping λ: the KKT system
///
/// [S H S + λ I, (C S)ᵀ; C S, 0] [y; ν] = [−S g; −c],  δ = S y,
///
/// in unknowns scaled by S = diag(1/√H_ii) (λ dimensionless, the solve well conditioned
/// whatever the units), factored once. The step meets the linearized continuity constraints
/// exactly (the damping shortens it only within them); the same matrix with g = 0 and the gaps
/// left after a step gives that step's second-order correction.
pub(super) struct Kkt<'a> {
    scale: Vec<f64>,
    /// The parameters (the first p unknowns).
    parameters: usize,
    /// The band's rows in KKT indices (segment states and multipliers, interleaved).
    order: &'a [usize],
    factors: Option<Factors>,
}

/// The band LU of the segment block A, the border B (band rows × p), X = A⁻¹B, and the LU of
/// the parameters' Schur complement K_pp − BᵀX.
struct Factors {
    band: BandLu,
    border: DMatrix<f64>,
    solved_border: DMatrix<f64>,
    schur: nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
}

impl<'a> Kkt<'a> {
    /// The system at `at` with damping λ = `damping`, for `parameters` parameters and the
    /// band order `order` (every other unknown and multiplier, in KKT indices, each once).
    pub(super) fn new(
        at: &Evaluation,
        damping: f64,
        parameters: usize,
        order: &'a [usize],
    ) -> Self {
        let h = &at.hessian;
        let q = h.nrows();
        let m = at.constraints.len();
        let p = parameters;
        let largest = (0..q).map(|i| h[(i, i)]).fold(0.0, f64::max).max(1e-300);
        let scale: Vec<f64> = (0..q)
            .map(|i| 1.0 / h[(i, i)].max(1e-12 * largest).sqrt())
            .collect();
        debug_assert_eq!(order.len() + p, q + m);
        let c = &at.constraint_jacobian;
        // Entry (a, b) of the scaled KKT matrix, both indices at or past the parameters'.
        let entry = |a: usize, b: usize| -> f64 {
            match (a < q, b < q) {
                (true, true) => {
                    let v = h[(a, b)] * scale[a] * scale[b];
                    if a == b {
                        v + damping
                    } else {
                        v
                    }
                }
                (false, true) => c[(a - q, b)] * scale[b],
                (true, false) => c[(b - q, a)] * scale[a],
                (false, false) => 0.0,
            }
        };
        let size = order.len();
        let mut width = 0;
        for (i, &a) in order.iter().enumerate() {
            for (j, &b) in order.iter().enumerate().skip(i + 1) {
                if entry(a, b) != 0.0 {
                    width = width.max(j - i);
                }
            }
        }
        let mut band = Band::zeros(size, width);
        for (i, &a) in order.iter().enumerate() {
            let from = i.saturating_sub(width);
            let to = (i + width).min(size.saturating_sub(1));
            for (j, &b) in order.iter().enumerate().take(to + 1).skip(from) {
                let index = band.at(i, j);
                band.data[index] = entry(a, b);
            }
        }
        let border = DMatrix::from_fn(size, p, |i, j| {
            let a = order[i];
            if a < q {
                h[(a, j)] * scale[a] * scale[j]
            } else {
                c[(a - q, j)] * scale[j]
            }
        });
        let factors = (size > 0).then(|| band.factor()).flatten().map(|band| {
            let mut solved_border = border.clone();
            for mut column in solved_border.column_iter_mut() {
                band.solve(column.as_mut_slice());
            }
            let mut schur = DMatrix::from_fn(p, p, |a, b| h[(a, b)] * scale[a] * scale[b]);
            for j in 0..p {
                schur[(j, j)] += damping;
            }
            schur -= border.transpose() * &solved_border;
            Factors {
                band,
                border,
                solved_border,
                schur: schur.lu(),
            }
        });
        Kkt {
            scale,
            parameters: p,
            order,
            factors,
        }
    }

    /// The solution of the scaled system K u = `rhs` (KKT indices); None when K is singular.
    pub(super) fn solve_scaled(&self, rhs: &[f64]) -> Option<Vec<f64>> {
        let factors = self.factors.as_ref()?;
        let p = self.parameters;
        let mut rest: Vec<f64> = self.order.iter().map(|&a| rhs[a]).collect();
        factors.band.solve(&mut rest);
        let reduced = DVector::from_fn(p, |j, _| rhs[j])
            - factors.border.transpose() * DVector::from_column_slice(&rest);
        let parameters = factors.schur.solve(&reduced)?;
        let correction = &factors.solved_border * &parameters;
        let mut solution = vec![0.0; rhs.len()];
        solution[..p].copy_from_slice(parameters.as_slice());
        for (i, &a) in self.order.iter().enumerate() {
            solution[a] = rest[i] - correction[i];
        }
        if solution.iter().any(|v| !v.is_finite()) {
            return None;
        }
        Some(solution)
    }

    /// The factor S_ii of unknown `i` (the unknowns' scale).
    pub(super) fn scale(&self, i: usize) -> f64 {
        self.scale[i]
    }

    /// δ and the multipliers ν for the right-hand side (−S g, −`gaps`), g = 0 when `gradient`
    /// is None (the correction that closes `gaps` at least cost); None when the system is
    /// singular.
    pub(super) fn solve(
        &self,
        gradient: Option<&DVector<f64>>,
        gaps: &[f64],
    ) -> Option<(DVector<f64>, Vec<f64>)> {
        let q = self.scale.len();
        let mut rhs = vec![0.0; q + gaps.len()];
        if let Some(g) = gradient {
            for a in 0..q {
                rhs[a] = -g[a] * self.scale[a];
            }
        }
        for (r, gap) in gaps.iter().enumerate() {
            rhs[q + r] = -gap;
        }
        let solution = self.solve_scaled(&rhs)?;
        let step = DVector::from_fn(q, |a, _| solution[a] * self.scale[a]);
        Some((step, solution[q..].to_vec()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform numbers in (−1, 1) from a fixed seed (a linear congruential generator).
    fn numbers(seed: u64) -> impl FnMut() -> f64 {
        let mut state = seed;
        move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    /// A multiple-shooting system: p parameters, `shots` segments of n states, residual rows
    /// that touch the parameters and one segment, constraints c_j = G_j s_j + P_j p − s_(j+1)
    /// for the segments that `continues`, and the order `band_order` gives them.
    fn system(p: usize, n: usize, continues: &[bool]) -> (Evaluation, Vec<usize>) {
        let mut random = numbers(7);
        let shots = continues.len();
        let q = p + n * shots;
        let mut hessian = DMatrix::zeros(q, q);
        for j in 0..shots {
            for _ in 0..2 * (p + n) {
                let mut row = DVector::zeros(q);
                for a in (0..p).chain(p + j * n..p + (j + 1) * n) {
                    // Magnitudes over six decades, as parameters and states in SI units have.
                    row[a] = random() * 10f64.powi((a % 7) as i32 - 3);
                }
                hessian += &row * row.transpose();
            }
        }
        let links: Vec<usize> = (0..shots).filter(|&j| continues[j]).collect();
        let mut constraint_jacobian = DMatrix::zeros(n * links.len(), q);
        for (r, &j) in links.iter().enumerate() {
            for i in 0..n {
                for a in (0..p).chain(p + j * n..p + (j + 1) * n) {
                    constraint_jacobian[(r * n + i, a)] = random();
                }
                constraint_jacobian[(r * n + i, p + (j + 1) * n + i)] = -1.0;
            }
        }
        let mut order = Vec::new();
        let mut link = 0;
        for (j, &c) in continues.iter().enumerate() {
            order.extend(p + j * n..p + (j + 1) * n);
            if c {
                order.extend(q + link * n..q + (link + 1) * n);
                link += 1;
            }
        }
        let evaluation = Evaluation {
            cost: 0.0,
            gradient: DVector::from_fn(q, |_, _| random()),
            constraints: (0..n * links.len()).map(|_| random()).collect(),
            hessian,
            constraint_jacobian,
            weighted_squares: 0.0,
            rows: 0,
            residuals: Vec::new(),
        };
        (evaluation, order)
    }

    /// The dense KKT solve the structured one replaces.
    fn dense(at: &Evaluation, damping: f64) -> DVector<f64> {
        let (h, c) = (&at.hessian, &at.constraint_jacobian);
        let (q, m) = (h.nrows(), c.nrows());
        let largest = (0..q).map(|i| h[(i, i)]).fold(0.0, f64::max);
        let scale: Vec<f64> = (0..q)
            .map(|i| 1.0 / h[(i, i)].max(1e-12 * largest).sqrt())
            .collect();
        let mut kkt = DMatrix::zeros(q + m, q + m);
        for a in 0..q {
            for b in 0..q {
                kkt[(a, b)] = h[(a, b)] * scale[a] * scale[b];
            }
            kkt[(a, a)] += damping;
            for r in 0..m {
                kkt[(q + r, a)] = c[(r, a)] * scale[a];
                kkt[(a, q + r)] = c[(r, a)] * scale[a];
            }
        }
        let rhs = DVector::from_fn(q + m, |i, _| {
            if i < q {
                -at.gradient[i] * scale[i]
            } else {
                -at.constraints[i - q]
            }
        });
        let y = kkt.lu().solve(&rhs).expect("nonsingular");
        DVector::from_fn(q, |i, _| y[i] * scale[i])
    }

    #[test]
    fn the_band_and_schur_solve_equals_the_dense_kkt_solve() {
        // Two logs: segments 0–3 chained, 4–5 chained; damping from Marquardt's start to tiny.
        let continues = [true, true, true, false, true, false];
        let (at, order) = system(3, 5, &continues);
        for damping in [1e-3, 1e-9, 1.0] {
            let kkt = Kkt::new(&at, damping, 3, &order);
            let (step, _) = kkt
                .solve(Some(&at.gradient), &at.constraints)
                .expect("nonsingular");
            let reference = dense(&at, damping);
            let error = (&step - &reference).amax() / reference.amax();
            assert!(error < 1e-10, "damping {damping}: relative error {error:e}");
            // The step meets the linearized constraints.
            let residual =
                &at.constraint_jacobian * &step + DVector::from_column_slice(&at.constraints);
            assert!(
                residual.amax() < 1e-9,
                "constraint residual {:e}",
                residual.amax()
            );
        }
    }

    #[test]
    fn a_singular_segment_block_is_refused_not_solved() {
        // No residual touches the segment states and no damping: the band has a zero pivot.
        let continues = [true, false];
        let (mut at, order) = system(2, 3, &continues);
        for a in 2..at.hessian.nrows() {
            for b in 0..at.hessian.ncols() {
                at.hessian[(a, b)] = 0.0;
                at.hessian[(b, a)] = 0.0;
            }
        }
        at.constraint_jacobian.fill(0.0);
        let kkt = Kkt::new(&at, 0.0, 2, &order);
        assert!(kkt.solve(Some(&at.gradient), &at.constraints).is_none());
    }
}
