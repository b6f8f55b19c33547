//! The one module with `unsafe` code: the call into gemm's raw-pointer matrix kernel,
//! behind strided views whose every bound is checked first (with checked arithmetic),
//! and the one-row dense layer compiled for AVX2 where the processor has it.

/// A strided read-only matrix view: element (r, c) at `data[r * rs + c * cs]`.
#[derive(Clone, Copy)]
pub(crate) struct View<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub rs: usize,
    pub cs: usize,
}

impl<'a> View<'a> {
    /// A row-major matrix with row stride `rs`.
    pub fn rows(data: &'a [f32], rows: usize, cols: usize, rs: usize) -> Self {
        Self {
            data,
            rows,
            cols,
            rs,
            cs: 1,
        }
    }

    /// The transpose (no copy).
    pub fn t(self) -> Self {
        Self {
            rows: self.cols,
            cols: self.rows,
            rs: self.cs,
            cs: self.rs,
            ..self
        }
    }

    /// Panics unless every element of the view lies inside `data` (checked arithmetic:
    /// an overflowing index is out of bounds too).
    fn check(&self) {
        if self.rows > 0 && self.cols > 0 {
            let last = (self.rows - 1)
                .checked_mul(self.rs)
                .and_then(|r| (self.cols - 1).checked_mul(self.cs)?.checked_add(r));
            assert!(
                last.is_some_and(|l| l < self.data.len()),
                "matrix view out of bounds"
            );
        }
    }
}

/// c (row-major, row stride `rsc`, `a.rows × b.cols`) = [c +] a · b, single-threaded.
#[allow(unsafe_code)] // the one call into gemm's raw-pointer kernel
pub(crate) fn matmul(c: &mut [f32], rsc: usize, a: View, b: View, accumulate: bool) {
    assert_eq!(a.cols, b.rows, "inner dimensions");
    a.check();
    b.check();
    let (m, n, k) = (a.rows, b.cols, a.cols);
    if m == 0 || n == 0 {
        return;
    }
    let end = (m - 1).checked_mul(rsc).and_then(|x| x.checked_add(n));
    assert!(end.is_some_and(|e| e <= c.len()), "output out of bounds");
    // The kernel takes strides as isize: each must fit.
    let stride = |x: usize| isize::try_from(x).expect("stride fits in isize");
    let (rsc_i, acs, ars, bcs, brs) = (
        stride(rsc),
        stride(a.cs),
        stride(a.rs),
        stride(b.cs),
        stride(b.rs),
    );
    if k == 0 {
        if !accumulate {
            for r in 0..m {
                c[r * rsc..r * rsc + n].fill(0.0);
            }
        }
        return;
    }
    // SAFETY: gemm reads a[i·rs + p·cs] for i < m, p < k and b[p·rs + j·cs] for p < k,
    // j < n, and writes c[i·rsc + j] for i < m, j < n. `check` proved (with checked
    // arithmetic) that the largest index of each view is inside its slice, and `end` that
    // the largest output index (m−1)·rsc + n − 1 is inside `c`; every stride fits in
    // isize. `c` is borrowed mutably, so it cannot alias `a` or `b`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            c.as_mut_ptr(),
            1,
            rsc_i,
            accumulate,
            a.data.as_ptr(),
            acs,
            ars,
            b.data.as_ptr(),
            bcs,
            brs,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// y = x · W + b for one row; W is [x.len() × y.len()] row-major. Plain loops (at batch 1
/// they beat any matrix-product call), compiled a second time for AVX2 and picked at run
/// time: the same multiplies and adds in the same order on each element (Rust never fuses
/// them), so both give the same bits; AVX2 does eight elements at once.
pub(crate) fn dense_row(x: &[f32], w: &[f32], b: &[f32], y: &mut [f32]) {
    assert_eq!(b.len(), y.len(), "bias width");
    row(x, w, Some(b), y);
}

/// y += x · W for one row, going on from where [`dense_row`] over the inputs before `x`
/// left `y`: the two calls make the same operations as one `dense_row` over both parts.
pub(crate) fn dense_row_onto(x: &[f32], w: &[f32], y: &mut [f32]) {
    row(x, w, None, y);
}

#[allow(unsafe_code)] // the call into the AVX2 build of the same safe loops
fn row(x: &[f32], w: &[f32], b: Option<&[f32]>, y: &mut [f32]) {
    assert_eq!(w.len(), x.len() * y.len(), "weight shape");
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: `dense_row_avx2` is safe code whose only requirement is the AVX2
        // instruction set, detected just above.
        unsafe { dense_row_avx2(x, w, b, y) };
        return;
    }
    dense_row_loops(x, w, b, y);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn dense_row_avx2(x: &[f32], w: &[f32], b: Option<&[f32]>, y: &mut [f32]) {
    dense_row_loops(x, w, b, y);
}

#[inline(always)]
fn dense_row_loops(x: &[f32], w: &[f32], b: Option<&[f32]>, y: &mut [f32]) {
    let n = y.len();
    if let Some(b) = b {
        y.copy_from_slice(b);
    }
    for (&xi, row) in x.iter().zip(w.chunks_exact(n.max(1))) {
        for (yj, wj) in y.iter_mut().zip(row) {
            *yj += xi * wj;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dispatched_row_equals_the_plain_loops_bit_for_bit() {
        let (k, n) = (37, 29);
        let val = |i: usize| ((i * 7919 % 1000) as f32 / 333.0 - 1.5).powi(3);
        let x: Vec<f32> = (0..k).map(val).collect();
        let w: Vec<f32> = (0..k * n).map(|i| val(i + 11)).collect();
        let b: Vec<f32> = (0..n).map(|i| val(i + 5)).collect();
        let (mut fast, mut plain) = (vec![0f32; n], vec![0f32; n]);
        dense_row(&x, &w, &b, &mut fast);
        dense_row_loops(&x, &w, Some(&b), &mut plain);
        let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&fast), bits(&plain));
        // And the loops are the layer: y_j = b_j + Σ_i x_i W_ij, summed in i's order.
        let j = 3;
        let mut want = b[j];
        for i in 0..k {
            want += x[i] * w[i * n + j];
        }
        assert_eq!(plain[j].to_bits(), want.to_bits());
        // In two parts: the same bits.
        let mut parts = vec![0f32; n];
        dense_row(&x[..20], &w[..20 * n], &b, &mut parts);
        dense_row_onto(&x[20..], &w[20 * n..], &mut parts);
        assert_eq!(bits(&parts), bits(&plain));
    }
}
