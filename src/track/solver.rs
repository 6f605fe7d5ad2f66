//! The fixed-size dense solve of ICP: normal equations JᵀWJ δ = −JᵀWr accumulated from sparse
//! Jacobian rows, Levenberg–Marquardt damping, and a Cholesky factorisation in place. Nothing
//! allocates: every buffer is an array of [`MAX_DOF`].

// Dense factorisation reads as index arithmetic; iterators would hide the triangle bounds.
#![allow(clippy::needless_range_loop)]

use crate::body::MAX_DOF;

/// Normal equations over `n` unknowns (n ≤ [`MAX_DOF`]).
#[derive(Clone)]
pub struct NormalEquations {
    n: usize,
    /// JᵀWJ, upper triangle filled by [`add`](Self::add) and mirrored by the solve.
    jtj: [[f64; MAX_DOF]; MAX_DOF],
    /// JᵀWr.
    jtr: [f64; MAX_DOF],
    /// Σ w r², the weighted cost of the rows added.
    cost: f64,
    /// Rows added.
    rows: usize,
}

/// Why a solve failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveError {
    /// The damped system is not positive definite (or has non-finite entries).
    NotPositiveDefinite,
}

impl NormalEquations {
    /// Empty equations over `n` unknowns (capped at [`MAX_DOF`]).
    pub fn new(n: usize) -> Self {
        NormalEquations {
            n: n.min(MAX_DOF),
            jtj: [[0.0; MAX_DOF]; MAX_DOF],
            jtr: [0.0; MAX_DOF],
            cost: 0.0,
            rows: 0,
        }
    }

    /// Number of unknowns.
    pub fn len(&self) -> usize {
        self.n
    }

    /// True when there are no unknowns.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Clears to zero, keeping the size.
    pub fn reset(&mut self) {
        for row in self.jtj.iter_mut().take(self.n) {
            row[..self.n].fill(0.0);
        }
        self.jtr[..self.n].fill(0.0);
        self.cost = 0.0;
        self.rows = 0;
    }

    /// Weighted cost Σ w r² of the rows added so far.
    pub fn cost(&self) -> f64 {
        self.cost
    }

    /// Rows added so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Adds one residual row r with weight w and sparse Jacobian entries (`columns[k]`,
    /// `values[k]`). Column indices must be distinct and below [`len`](Self::len).
    pub fn add(&mut self, columns: &[usize], values: &[f64], residual: f64, weight: f64) {
        let m = columns.len().min(values.len());
        for a in 0..m {
            let (ca, va) = (columns[a], values[a] * weight);
            if ca >= self.n {
                continue;
            }
            self.jtr[ca] += va * residual;
            for b in 0..m {
                let cb = columns[b];
                // Upper triangle only; the solve mirrors it.
                if cb >= ca && cb < self.n {
                    self.jtj[ca][cb] += va * values[b];
                }
            }
        }
        self.cost += weight * residual * residual;
        self.rows += 1;
    }

    /// Adds a three-row block: residual vector `residual`, and for each column `columns[k]`
    /// the derivative of the residual vector `derivatives[k]`, all with weight w. Equivalent
    /// to three [`add`](Self::add) calls, at a third of the cost.
    pub fn add_block(
        &mut self,
        columns: &[usize],
        derivatives: &[glam::DVec3],
        residual: glam::DVec3,
        weight: f64,
    ) {
        let m = columns.len().min(derivatives.len());
        for a in 0..m {
            let ca = columns[a];
            if ca >= self.n {
                continue;
            }
            let ga = derivatives[a] * weight;
            self.jtr[ca] += ga.dot(residual);
            for b in 0..m {
                let cb = columns[b];
                if cb >= ca && cb < self.n {
                    self.jtj[ca][cb] += ga.dot(derivatives[b]);
                }
            }
        }
        self.cost += weight * residual.length_squared();
        self.rows += 3;
    }

    /// Adds Tᵀ M T to JᵀWJ and Tᵀ b to JᵀWr, where T's column k is `twists[columns[k]]` and
    /// M (symmetric, upper triangle used) and b come from rows whose derivatives are linear in
    /// a 6-vector twist. Adds no cost or rows (see [`add_cost`](Self::add_cost)).
    pub fn add_projected(
        &mut self,
        columns: &[usize],
        twists: &[[f64; 6]],
        m: &[[f64; 6]; 6],
        b: &[f64; 6],
    ) {
        let mut full = [[0.0f64; 6]; 6];
        for p in 0..6 {
            for q in 0..6 {
                full[p][q] = if q >= p { m[p][q] } else { m[q][p] };
            }
        }
        for (ka, &ca) in columns.iter().enumerate() {
            let Some(ta) = twists.get(ca) else { continue };
            if ca >= self.n {
                continue;
            }
            // u = M tₐ
            let mut u = [0.0f64; 6];
            for p in 0..6 {
                u[p] = (0..6).map(|q| full[p][q] * ta[q]).sum();
            }
            self.jtr[ca] += (0..6).map(|p| ta[p] * b[p]).sum::<f64>();
            for &cb in &columns[ka..] {
                let Some(tb) = twists.get(cb) else { continue };
                if cb < self.n {
                    let v: f64 = (0..6).map(|p| tb[p] * u[p]).sum();
                    let (i, j) = (ca.min(cb), ca.max(cb));
                    self.jtj[i][j] += v;
                }
            }
        }
    }

    /// Adds to the recorded cost and row count (for rows folded in by
    /// [`add_projected`](Self::add_projected)).
    pub fn add_cost(&mut self, cost: f64, rows: usize) {
        self.cost += cost;
        self.rows += rows;
    }

    /// Adds another set of equations over the same unknowns (built from other rows).
    pub fn add_equations(&mut self, other: &NormalEquations) {
        let n = self.n.min(other.n);
        for i in 0..n {
            for j in i..n {
                self.jtj[i][j] += other.jtj[i][j];
            }
            self.jtr[i] += other.jtr[i];
        }
        self.cost += other.cost;
        self.rows += other.rows;
    }

    /// Adds the prior term stiffness·(x_i − target_i)² for unknown `i` at the current offset
    /// `offset` = x_i − target_i (the linearisation point's distance from the target).
    pub fn add_prior(&mut self, i: usize, stiffness: f64, offset: f64) {
        if i < self.n && stiffness > 0.0 && offset.is_finite() {
            self.jtj[i][i] += stiffness;
            self.jtr[i] += stiffness * offset;
            self.cost += stiffness * offset * offset;
        }
    }

    /// Solves (JᵀWJ + λ·diag(JᵀWJ) + μI) δ = −JᵀWr into `delta[..len]`: Levenberg–Marquardt
    /// with relative damping λ and absolute damping μ (the latter keeps DoF the data do not
    /// observe where they are).
    pub fn solve(&self, lambda: f64, mu: f64, delta: &mut [f64]) -> Result<(), SolveError> {
        let n = self.n;
        if delta.len() < n {
            return Err(SolveError::NotPositiveDefinite);
        }
        let mut a = [[0.0f64; MAX_DOF]; MAX_DOF];
        for i in 0..n {
            for j in i..n {
                a[i][j] = self.jtj[i][j];
                a[j][i] = self.jtj[i][j];
            }
            a[i][i] += lambda * self.jtj[i][i] + mu;
        }
        cholesky_in_place(&mut a, n)?;
        let mut b = [0.0f64; MAX_DOF];
        for i in 0..n {
            b[i] = -self.jtr[i];
        }
        // Forward then back substitution with the lower factor L (A = L Lᵀ).
        for i in 0..n {
            let mut s = b[i];
            for k in 0..i {
                s -= a[i][k] * b[k];
            }
            b[i] = s / a[i][i];
        }
        for i in (0..n).rev() {
            let mut s = b[i];
            for k in i + 1..n {
                s -= a[k][i] * b[k];
            }
            b[i] = s / a[i][i];
        }
        if b[..n].iter().any(|v| !v.is_finite()) {
            return Err(SolveError::NotPositiveDefinite);
        }
        delta[..n].copy_from_slice(&b[..n]);
        Ok(())
    }
}

impl NormalEquations {
    /// Sets entry (i, j) of JᵀWJ (the upper triangle is stored: (i, j) and (j, i) are one).
    pub fn set(&mut self, i: usize, j: usize, value: f64) {
        let (i, j) = (i.min(j), i.max(j));
        if j < self.n {
            self.jtj[i][j] = value;
        }
    }

    /// Sets entry i of JᵀWr.
    pub fn set_gradient(&mut self, i: usize, value: f64) {
        if i < self.n {
            self.jtr[i] = value;
        }
    }

    /// JᵀWr, one entry per unknown.
    pub fn gradient(&self) -> &[f64] {
        &self.jtr[..self.n]
    }

    /// Solves (JᵀWJ + μI) X = B in place for the first `m` columns of `b` (row i of `b` is
    /// unknown i): the marginalisation of these unknowns out of a larger problem.
    pub fn solve_columns<const M: usize>(
        &self,
        mu: f64,
        b: &mut [[f64; M]; MAX_DOF],
        m: usize,
    ) -> Result<(), SolveError> {
        let n = self.n;
        let m = m.min(M);
        let mut a = [[0.0f64; MAX_DOF]; MAX_DOF];
        for i in 0..n {
            for j in i..n {
                a[i][j] = self.jtj[i][j];
                a[j][i] = self.jtj[i][j];
            }
            a[i][i] += mu;
        }
        cholesky_in_place(&mut a, n)?;
        for col in 0..m {
            for i in 0..n {
                let mut s = b[i][col];
                for k in 0..i {
                    s -= a[i][k] * b[k][col];
                }
                b[i][col] = s / a[i][i];
            }
            for i in (0..n).rev() {
                let mut s = b[i][col];
                for k in i + 1..n {
                    s -= a[k][i] * b[k][col];
                }
                b[i][col] = s / a[i][i];
            }
        }
        if b[..n]
            .iter()
            .any(|row| row[..m].iter().any(|v| !v.is_finite()))
        {
            return Err(SolveError::NotPositiveDefinite);
        }
        Ok(())
    }
}

/// Replaces the lower triangle of the symmetric matrix `a` (n × n) with its Cholesky factor.
fn cholesky_in_place(a: &mut [[f64; MAX_DOF]; MAX_DOF], n: usize) -> Result<(), SolveError> {
    for j in 0..n {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if d.is_nan() || d <= 1e-300 || !d.is_finite() {
            return Err(SolveError::NotPositiveDefinite);
        }
        let d = d.sqrt();
        a[j][j] = d;
        for i in j + 1..n {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / d;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_small_least_squares_problem_exactly() {
        // Rows of x + 2y = 5, 3x − y = 1, x + y = 3 at the origin: residual r = Jx − b.
        let mut eq = NormalEquations::new(2);
        for (j, b) in [([1.0, 2.0], 5.0), ([3.0, -1.0], 1.0), ([1.0, 1.0], 3.0)] {
            eq.add(&[0, 1], &j, -b, 1.0);
        }
        let mut d = [0.0; 2];
        eq.solve(0.0, 0.0, &mut d).unwrap();
        // The exact solution x = 1, y = 2 satisfies all three.
        assert!(
            (d[0] - 1.0).abs() < 1e-12 && (d[1] - 2.0).abs() < 1e-12,
            "{d:?}"
        );
    }

    #[test]
    fn an_unobserved_unknown_needs_damping() {
        let mut eq = NormalEquations::new(2);
        eq.add(&[0], &[1.0], -1.0, 1.0);
        let mut d = [0.0; 2];
        assert_eq!(
            eq.solve(0.0, 0.0, &mut d),
            Err(SolveError::NotPositiveDefinite)
        );
        eq.solve(0.0, 1e-6, &mut d).unwrap();
        assert!((d[0] - 1.0).abs() < 1e-5 && d[1] == 0.0);
    }

    #[test]
    fn a_block_equals_three_rows() {
        use glam::DVec3;
        let (g, r) = (
            [DVec3::new(1.0, 2.0, 0.5), DVec3::new(-1.0, 0.3, 2.0)],
            DVec3::new(0.2, -0.4, 1.0),
        );
        let mut a = NormalEquations::new(2);
        a.add_block(&[0, 1], &g, r, 0.7);
        let mut b = NormalEquations::new(2);
        for k in 0..3 {
            b.add(&[0, 1], &[g[0][k], g[1][k]], r[k], 0.7);
        }
        let (mut da, mut db) = ([0.0; 2], [0.0; 2]);
        a.solve(0.0, 1e-9, &mut da).unwrap();
        b.solve(0.0, 1e-9, &mut db).unwrap();
        assert!((da[0] - db[0]).abs() < 1e-12 && (da[1] - db[1]).abs() < 1e-12);
        assert!((a.cost() - b.cost()).abs() < 1e-12);
    }

    #[test]
    fn the_prior_pulls_towards_its_target() {
        let mut eq = NormalEquations::new(1);
        // No data, a prior 0.5 away: the step goes all the way.
        eq.add_prior(0, 10.0, 0.5);
        let mut d = [0.0; 1];
        eq.solve(0.0, 0.0, &mut d).unwrap();
        assert!((d[0] + 0.5).abs() < 1e-12);
    }
}
