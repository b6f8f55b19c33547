//! The one module with `unsafe` code: the call into gemm's raw-pointer matrix kernel,
//! behind strided views whose every bound is checked first (with checked arithmetic).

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
