//! Aggregation multigrid preconditioner for the conjugate gradients of the implicit and static
//! solves on large surfaces.
//!
//! The block-Jacobi preconditioner leaves the condition number of `A = M + h D + h² K` at
//! about `h² λ_max(M⁻¹ K)`, which grows like `1/L²` with the edge length `L`: the 100 000-vertex
//! lens needs 200–300 CG iterations per step. Aggregation multigrid (Vaněk, Mandel & Brezina,
//! "Algebraic multigrid by smoothed aggregation for second and fourth order elliptic problems",
//! Computing 56, 1996, §3: the aggregation algorithm; the tentative prolongator of the
//! translations) removes the smooth error on coarser graphs:
//!
//! * **Aggregates**: Vaněk et al.'s three passes on the graph of the springs between free
//!   particles: (1) a particle whose neighbours are all unaggregated starts an aggregate with
//!   them; (2) the rest join an aggregated neighbour; (3) what is left forms aggregates with its
//!   unaggregated neighbours. Repeated on the coarse graph until at most 200 nodes remain.
//! * **Prolongator**: the *unsmoothed* tentative one, a particle moves with the translation of its
//!   aggregate (3 × 3 identity blocks: the three translations as near-null space; rotations are
//!   not represented, which is adequate here because the mass term `M` dominates the coarse
//!   scales of `M + h² K`).
//! * **Coarse operators**: Galerkin `A_c = Pᵀ A P`. With this prolongator a coarse operator has
//!   the same form as the fine one: a 3 × 3 block per node (summed masses, and the springs to
//!   constrained particles) plus one symmetric 3 × 3 block per pair of neighbouring aggregates
//!   (the sum of the blocks of the springs between them); springs inside an aggregate drop out.
//!   The graph part (aggregates, coarse edges, which fine edge feeds which coarse one) is built
//!   once per set of constrained particles; the values are re-summed at every solve.
//! * **Cycle**: a symmetric V-cycle, one sweep of damped block Jacobi (`ω = 2/3`) before and
//!   after the coarse correction on every level, a dense Cholesky factorisation on the coarsest.
//!   Symmetric and positive definite, so it is a valid CG preconditioner whatever its quality.
//!
//! The rank-one volume term of `A` is left out of the preconditioner (CG handles a rank-one
//! difference in at most one extra iteration), and so is the curvature of the volume term in the
//! exact Hessian of the static solve.

use nalgebra::{DMatrix, Matrix3};

use crate::system::{LinearSystem, SpringSystem, V3};

type M3 = Matrix3<f64>;

/// Damping of the Jacobi sweeps.
const OMEGA: f64 = 2.0 / 3.0;
/// The coarsest level has at most this many nodes.
const COARSEST: usize = 200;

/// One coarse level: `A_c p = D p + Σ_e B_e (p_i − p_j)` (scattered with signs).
#[derive(Clone, Debug, Default)]
struct Level {
    n: usize,
    /// Coarse edges `(I, J)`, `I < J`.
    edges: Vec<(u32, u32)>,
    /// Per node: mass and anchor block (not the edge sums).
    diag: Vec<M3>,
    /// Per edge.
    blk: Vec<M3>,
    /// Inverted full diagonal blocks (`diag` + the incident edge blocks).
    dinv: Vec<M3>,
    /// For the next level: this level's node → aggregate.
    agg: Vec<u32>,
    /// For the next level: this level's edge → coarse edge (`u32::MAX` inside an aggregate).
    emap: Vec<u32>,
}

impl Level {
    fn apply(&self, p: &[V3], y: &mut [V3]) {
        for ((y, d), p) in y.iter_mut().zip(&self.diag).zip(p) {
            *y = d * p;
        }
        for (&(i, j), b) in self.edges.iter().zip(&self.blk) {
            let (i, j) = (i as usize, j as usize);
            let w = b * (p[i] - p[j]);
            y[i] += w;
            y[j] -= w;
        }
    }
}

/// The multigrid hierarchy of one [`LinearSystem`] pattern.
#[derive(Clone, Debug, Default)]
pub(crate) struct Amg {
    /// Free-particle mask the graph part was built for.
    mask: Vec<bool>,
    nsprings: usize,
    /// Fine particle → level-1 node (`u32::MAX` for constrained particles).
    agg0: Vec<u32>,
    /// Spring → level-1 edge (`u32::MAX` inside an aggregate or touching a constrained
    /// particle).
    emap0: Vec<u32>,
    levels: Vec<Level>,
    coarse: Option<nalgebra::Cholesky<f64, nalgebra::Dyn>>,
    // Work vectors per level: right-hand side, solution, residual.
    work: Vec<[Vec<V3>; 3]>,
    fine_r: Vec<V3>,
    fine_t: Vec<V3>,
}

/// Adjacency (CSR) of an edge list on `n` nodes, skipping edges with an end not in `keep`.
fn adjacency(n: usize, edges: &[(u32, u32)], keep: impl Fn(usize) -> bool) -> (Vec<u32>, Vec<u32>) {
    let mut deg = vec![0u32; n + 1];
    for &(i, j) in edges {
        if keep(i as usize) && keep(j as usize) && i != j {
            deg[i as usize + 1] += 1;
            deg[j as usize + 1] += 1;
        }
    }
    for k in 0..n {
        deg[k + 1] += deg[k];
    }
    let mut adj = vec![0u32; deg[n] as usize];
    let mut fill = deg.clone();
    for &(i, j) in edges {
        if keep(i as usize) && keep(j as usize) && i != j {
            adj[fill[i as usize] as usize] = j;
            fill[i as usize] += 1;
            adj[fill[j as usize] as usize] = i;
            fill[j as usize] += 1;
        }
    }
    (deg, adj)
}

/// Vaněk–Mandel–Brezina aggregation of the nodes with `keep`; returns node → aggregate
/// (`u32::MAX` for the others) and the number of aggregates.
fn aggregate(
    n: usize,
    off: &[u32],
    adj: &[u32],
    keep: impl Fn(usize) -> bool,
) -> (Vec<u32>, usize) {
    const NONE: u32 = u32::MAX;
    let mut agg = vec![NONE; n];
    let nb = |i: usize| &adj[off[i] as usize..off[i + 1] as usize];
    let mut count = 0u32;
    // Pass 1: a node and its whole (unaggregated) neighbourhood.
    for i in 0..n {
        if !keep(i) || agg[i] != NONE || nb(i).iter().any(|&j| agg[j as usize] != NONE) {
            continue;
        }
        agg[i] = count;
        for &j in nb(i) {
            agg[j as usize] = count;
        }
        count += 1;
    }
    // Pass 2: join a neighbouring aggregate of pass 1.
    let first = agg.clone();
    for (i, a) in agg.iter_mut().enumerate() {
        if keep(i) && *a == NONE {
            if let Some(&j) = nb(i).iter().find(|&&j| first[j as usize] != NONE) {
                *a = first[j as usize];
            }
        }
    }
    // Pass 3: what is left, with its unaggregated neighbours (or alone).
    for i in 0..n {
        if keep(i) && agg[i] == NONE {
            agg[i] = count;
            for &j in nb(i) {
                if agg[j as usize] == NONE {
                    agg[j as usize] = count;
                }
            }
            count += 1;
        }
    }
    (agg, count as usize)
}

/// Coarse edges of `edges` under `agg`: the sorted unique pairs of distinct aggregates and the
/// map from each edge to its coarse edge (`u32::MAX` when internal or dropped).
fn coarse_edges(edges: &[(u32, u32)], agg: &[u32]) -> (Vec<(u32, u32)>, Vec<u32>) {
    let mut pairs: Vec<(u32, u32, u32)> = Vec::with_capacity(edges.len());
    for (e, &(i, j)) in edges.iter().enumerate() {
        let (a, b) = (agg[i as usize], agg[j as usize]);
        if a != u32::MAX && b != u32::MAX && a != b {
            pairs.push((a.min(b), a.max(b), e as u32));
        }
    }
    pairs.sort_unstable();
    let mut out = Vec::new();
    let mut emap = vec![u32::MAX; edges.len()];
    for (a, b, e) in pairs {
        if out.last() != Some(&(a, b)) {
            out.push((a, b));
        }
        emap[e as usize] = (out.len() - 1) as u32;
    }
    (out, emap)
}

fn invert(m: &M3) -> M3 {
    m.try_inverse().unwrap_or_else(|| {
        M3::from_diagonal(&m.diagonal().map(|x| if x > 0.0 { 1.0 / x } else { 0.0 }))
    })
}

impl Amg {
    /// Whether the graph part must be rebuilt for this system and mask.
    fn stale(&self, sys: &SpringSystem, mask: &[bool]) -> bool {
        self.mask != mask || self.nsprings != sys.springs.len()
    }

    fn build_graph(&mut self, sys: &SpringSystem, mask: &[bool]) {
        let n = sys.len();
        self.mask = mask.to_vec();
        self.nsprings = sys.springs.len();
        let fine_edges: Vec<(u32, u32)> = sys.springs.iter().map(|s| (s.i, s.j)).collect();
        let (off, adj) = adjacency(n, &fine_edges, |i| mask[i]);
        let (agg0, mut nc) = aggregate(n, &off, &adj, |i| mask[i]);
        let (mut edges, emap0) = coarse_edges(&fine_edges, &agg0);
        self.agg0 = agg0;
        self.emap0 = emap0;
        self.levels.clear();
        loop {
            let mut lev = Level {
                n: nc,
                edges,
                ..Level::default()
            };
            if nc <= COARSEST {
                self.levels.push(lev);
                break;
            }
            let (off, adj) = adjacency(nc, &lev.edges, |_| true);
            let (agg, nn) = aggregate(nc, &off, &adj, |_| true);
            if nn * 10 > nc * 9 {
                // Coarsening stalled (a graph of isolated nodes): stop here.
                self.levels.push(lev);
                break;
            }
            let (ce, emap) = coarse_edges(&lev.edges, &agg);
            lev.agg = agg;
            lev.emap = emap;
            self.levels.push(lev);
            edges = ce;
            nc = nn;
        }
        self.work = self
            .levels
            .iter()
            .map(|l| std::array::from_fn(|_| vec![V3::zeros(); l.n]))
            .collect();
    }

    /// Sums the values of `lin` into the coarse levels (rebuilding the graph part when the
    /// constrained set changed) and factorises the coarsest.
    pub fn setup(&mut self, sys: &SpringSystem, lin: &LinearSystem, mask: &[bool]) {
        if self.stale(sys, mask) {
            self.build_graph(sys, mask);
        }
        let Some(l1) = self.levels.first_mut() else {
            return;
        };
        l1.diag.clear();
        l1.diag.resize(l1.n, M3::zeros());
        l1.blk.clear();
        l1.blk.resize(l1.edges.len(), M3::zeros());
        for (i, &a) in self.agg0.iter().enumerate() {
            if a != u32::MAX {
                l1.diag[a as usize] += M3::identity() * lin.diag[i];
            }
        }
        for (b, &ce) in lin.blk.iter().zip(&self.emap0) {
            let (i, j) = (b.i as usize, b.j as usize);
            let u = V3::new(b.u[0] as f64, b.u[1] as f64, b.u[2] as f64);
            let m =
                M3::identity() * (b.a.max(0.0) as f64) + u * u.transpose() * (b.bk + b.bc) as f64;
            if ce != u32::MAX {
                l1.blk[ce as usize] += m;
            } else {
                // Inside an aggregate (drops out) or to a constrained particle (an anchor).
                match (mask[i], mask[j]) {
                    (true, false) => l1.diag[self.agg0[i] as usize] += m,
                    (false, true) => l1.diag[self.agg0[j] as usize] += m,
                    _ => {}
                }
            }
        }
        for k in 0..self.levels.len() {
            let (done, rest) = self.levels.split_at_mut(k + 1);
            let lev = &mut done[k];
            let mut full = lev.diag.clone();
            for (&(i, j), b) in lev.edges.iter().zip(&lev.blk) {
                full[i as usize] += b;
                full[j as usize] += b;
            }
            lev.dinv = full.iter().map(invert).collect();
            if let Some(next) = rest.first_mut() {
                next.diag.clear();
                next.diag.resize(next.n, M3::zeros());
                next.blk.clear();
                next.blk.resize(next.edges.len(), M3::zeros());
                for (i, &a) in lev.agg.iter().enumerate() {
                    next.diag[a as usize] += lev.diag[i];
                }
                for (b, &ce) in lev.blk.iter().zip(&lev.emap) {
                    if ce != u32::MAX {
                        next.blk[ce as usize] += b;
                    }
                }
            } else {
                // Coarsest: dense Cholesky.
                let n = lev.n;
                let mut a = DMatrix::<f64>::zeros(3 * n, 3 * n);
                for (i, d) in full.iter().enumerate() {
                    a.fixed_view_mut::<3, 3>(3 * i, 3 * i).copy_from(d);
                }
                for (&(i, j), b) in lev.edges.iter().zip(&lev.blk) {
                    let (i, j) = (i as usize, j as usize);
                    let mut v = a.fixed_view_mut::<3, 3>(3 * i, 3 * j);
                    v -= b;
                    let mut v = a.fixed_view_mut::<3, 3>(3 * j, 3 * i);
                    v -= b;
                }
                self.coarse = a.cholesky();
            }
        }
    }

    /// `z = B r` for the fine residual `r` (zero on constrained particles), with `pre` the
    /// inverted fine diagonal blocks and `lin` the fine operator; `z` is zero on constrained
    /// particles.
    pub fn apply(&mut self, lin: &LinearSystem, pre: &[M3], r: &[V3], z: &mut [V3]) {
        let n = r.len();
        // Pre-smoothing from zero: z = ω D⁻¹ r.
        for i in 0..n {
            z[i] = if self.mask[i] {
                pre[i] * r[i] * OMEGA
            } else {
                V3::zeros()
            };
        }
        if self.levels.is_empty() {
            return;
        }
        // Residual, restricted.
        self.fine_r.resize(n, V3::zeros());
        self.fine_t.resize(n, V3::zeros());

        lin.apply_springs(z, &mut self.fine_t);
        {
            let b = &mut self.work[0][0];
            b.iter_mut().for_each(|v| *v = V3::zeros());
            for (i, &ri) in r.iter().enumerate() {
                let a = self.agg0[i];
                if a != u32::MAX {
                    b[a as usize] += ri - self.fine_t[i];
                }
            }
        }
        self.vcycle(0);
        for (i, zi) in z[..n].iter_mut().enumerate() {
            let a = self.agg0[i];
            if a != u32::MAX {
                *zi += self.work[0][1][a as usize];
            }
        }
        // Post-smoothing (one sweep: measured on the 100 000-vertex lens, three sweeps cut
        // the CG iterations from about 90 to 63 per step, not enough to pay for their four
        // extra operator products).
        lin.apply_springs(z, &mut self.fine_t);
        for i in 0..n {
            if self.mask[i] {
                z[i] += pre[i] * (r[i] - self.fine_t[i]) * OMEGA;
            }
        }
    }

    /// Solves approximately `A_k x = b` on level `k` (`work[k][0]` → `work[k][1]`).
    fn vcycle(&mut self, k: usize) {
        let last = k + 1 == self.levels.len();
        if last {
            let [b, x, _] = &mut self.work[k];
            match &self.coarse {
                Some(ch) => {
                    let mut v = nalgebra::DVector::<f64>::zeros(3 * b.len());
                    for (i, p) in b.iter().enumerate() {
                        v.fixed_rows_mut::<3>(3 * i).copy_from(p);
                    }
                    ch.solve_mut(&mut v);
                    for (i, p) in x.iter_mut().enumerate() {
                        *p = v.fixed_rows::<3>(3 * i).into_owned();
                    }
                }
                None => {
                    let lev = &self.levels[k];
                    for i in 0..b.len() {
                        x[i] = lev.dinv[i] * b[i];
                    }
                }
            }
            return;
        }
        {
            let lev = &self.levels[k];
            let [b, x, r] = &mut self.work[k];
            for i in 0..lev.n {
                x[i] = lev.dinv[i] * b[i] * OMEGA;
            }
            lev.apply(x, r);
            let (head, tail) = self.work.split_at_mut(k + 1);
            let [b, _, r] = &head[k];
            let nb = &mut tail[0][0];
            nb.iter_mut().for_each(|v| *v = V3::zeros());
            for (i, &a) in lev.agg.iter().enumerate() {
                nb[a as usize] += b[i] - r[i];
            }
        }
        self.vcycle(k + 1);
        let (head, tail) = self.work.split_at_mut(k + 1);
        let lev = &self.levels[k];
        let [b, x, r] = &mut head[k];
        let xc = &tail[0][1];
        for (i, &a) in lev.agg.iter().enumerate() {
            x[i] += xc[a as usize];
        }
        lev.apply(x, r);
        for i in 0..lev.n {
            x[i] += lev.dinv[i] * (b[i] - r[i]) * OMEGA;
        }
    }
}
