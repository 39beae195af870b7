//! The tape: a Wengert list of a closed set of ops, evaluated eagerly, differentiated by one
//! reverse pass.
//!
//! Tensors are laid out as the paper writes them: time before channels. A batch of clips is
//! `(batch, frames, channels)`; a dense layer's input is `(batch, features)`. Parameters are
//! borrowed, not copied, so recording the 59 M-value dense layer costs nothing.

use crate::scalar::Scalar;
use crate::{conv, matmul};
use ndarray::{
    Array2, ArrayD, ArrayView1, ArrayView2, ArrayView3, ArrayViewD, Axis, CowArray, Ix2, Ix3,
    IxDyn, Slice,
};

/// Every other frame from `first` (0 or 1) on. (`slice_axis` rather than `s!`, whose
/// expansion allows unsafe code, which the workspace forbids.)
fn alternate(first: usize) -> Slice {
    Slice::new(first as isize, None, 2)
}

/// Frames `start..end` (`None`: to the end).
fn frames(start: usize, end: Option<usize>) -> Slice {
    Slice::new(start as isize, end.map(|e| e as isize), 1)
}

/// Panics unless `real` gives each of `batch` windows 1 to `count` real frames.
#[track_caller]
fn check_real(real: &[usize], batch: usize, count: usize) {
    assert_eq!(real.len(), batch, "one real-frame count per window");
    assert!(
        real.iter().all(|&r| (1..=count).contains(&r)),
        "real frames {real:?} out of 1..={count}"
    );
}

/// A value recorded on a [`Tape`]: an index into it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Var(usize);

#[derive(Debug)]
enum Op<T> {
    /// An input or a parameter.
    Leaf,
    MatMul(Var, Var),
    /// `x · wᵀ + b` with `w` as PyTorch stores it, `(out, in)`.
    Linear {
        x: Var,
        w: Var,
        b: Var,
    },
    AddBias(Var, Var),
    /// Same padding, stride 1; `columns` is the im2col matrix, kept only where the weight's
    /// gradient will be wanted (the input's needs the weight alone).
    Conv1d {
        x: Var,
        w: Var,
        b: Var,
        columns: Option<Array2<T>>,
    },
    /// `conv1d(upsample2(x))` as one product on `x`: `columns` its im2col over the folded
    /// taps (kept as [`Op::Conv1d`]'s), `folded` the weight folded onto them
    /// (`conv::upsampled_weight`).
    Upsample2Conv1d {
        x: Var,
        w: Var,
        b: Var,
        columns: Option<Array2<T>>,
        folded: Array2<T>,
    },
    /// For each output value, whether the second of its two inputs was the larger.
    MaxPool2 {
        x: Var,
        took_second: Vec<bool>,
    },
    Upsample2(Var),
    Relu(Var),
    Elu(Var),
    Reshape(Var),
    /// Frames `start..` of `(batch, frames, channels)`, as many as the value has.
    Frames {
        x: Var,
        start: usize,
    },
    /// Along the last axis of two matrices.
    Concat(Var, Var),
    Add(Var, Var),
    Scale(Var, T),
    Sum(Var),
    Mean(Var),
    MeanSquaredError(Var, Var),
    /// Over `(batch, frames, channels)`, each window's first `real[w]` frames only.
    MeanSquaredErrorOverFrames {
        a: Var,
        b: Var,
        real: Vec<usize>,
    },
    /// Each window's frame pairs within its first `real[w]` frames.
    Smoothness {
        x: Var,
        real: Vec<usize>,
    },
}

#[derive(Debug)]
struct Node<'p, T> {
    value: CowArray<'p, T, IxDyn>,
    op: Op<T>,
    needs_grad: bool,
    /// Whether an op that needs a gradient took this value as an input, so that the reverse
    /// pass may read it: [`Tape::release`] keeps such values.
    read_backward: bool,
    /// Dropped by [`Tape::release`]: reading it is a bug in the caller.
    released: bool,
}

/// The record of one evaluation. Ops compute their value at once; [`Tape::backward`] then
/// returns the gradient of a scalar with respect to every value that needs one.
#[derive(Debug, Default)]
pub struct Tape<'p, T: Scalar> {
    nodes: Vec<Node<'p, T>>,
}

/// Gradients from one reverse pass, by [`Var`]; values that need none have none.
#[derive(Debug, Clone)]
pub struct Gradients<T> {
    grads: Vec<Option<ArrayD<T>>>,
}

impl<T: Scalar> Gradients<T> {
    /// No gradients; a pool for [`Tape::backward_reusing`].
    pub fn empty() -> Gradients<T> {
        Gradients { grads: Vec::new() }
    }

    /// Puts a gradient (or a spare buffer) at `var`.
    pub fn put(&mut self, var: Var, gradient: ArrayD<T>) {
        if self.grads.len() <= var.0 {
            self.grads.resize_with(var.0 + 1, || None);
        }
        self.grads[var.0] = Some(gradient);
    }

    /// The gradient of `var`, if the output depended on it and it asked for one.
    pub fn get(&self, var: Var) -> Option<&ArrayD<T>> {
        self.grads.get(var.0).and_then(Option::as_ref)
    }

    /// Takes the gradient of `var` out.
    pub fn take(&mut self, var: Var) -> Option<ArrayD<T>> {
        self.grads.get_mut(var.0).and_then(Option::take)
    }
}

impl<'p, T: Scalar> Tape<'p, T> {
    /// An empty tape.
    pub fn new() -> Self {
        Tape { nodes: Vec::new() }
    }

    /// The value of `var`.
    pub fn value(&self, var: Var) -> ArrayViewD<'_, T> {
        self.v(var).view()
    }

    /// Frees the value of `var`, an op's result that nothing will read again, unless the
    /// reverse pass may need it. With no gradient to compute (inference, a frozen network's
    /// forward pass) a layer's input is then freed as soon as the next layer has it, as
    /// PyTorch frees it under `no_grad`, instead of every value living as long as the tape:
    /// at batch 32 the paper's network held 30 MB of values to its end, which glibc mapped
    /// afresh on every pass and gave back after it. Inputs and parameters stay. Reading a
    /// released value panics.
    pub fn release(&mut self, var: Var) {
        let node = &mut self.nodes[var.0];
        // A value with a gradient of its own is read by its op's reverse step (ReLU, ELU).
        if !node.needs_grad && !node.read_backward && !matches!(node.op, Op::Leaf) {
            node.value = CowArray::from(ArrayD::zeros(IxDyn(&[0])));
            node.released = true;
        }
    }

    /// How many scalars the tape's own values hold (borrowed parameters and released values
    /// hold none): what a pass costs in memory, beside the parameters.
    pub fn held_scalars(&self) -> usize {
        self.nodes
            .iter()
            .filter(|node| node.value.is_owned())
            .map(|node| node.value.len())
            .sum()
    }

    /// Number of recorded values.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Whether nothing is recorded.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    fn push(&mut self, value: CowArray<'p, T, IxDyn>, op: Op<T>, needs_grad: bool) -> Var {
        self.nodes.push(Node {
            value,
            op,
            needs_grad,
            read_backward: false,
            released: false,
        });
        Var(self.nodes.len() - 1)
    }

    fn derived(&mut self, value: ArrayD<T>, op: Op<T>, inputs: &[Var]) -> Var {
        let needs_grad = inputs.iter().any(|v| self.nodes[v.0].needs_grad);
        if needs_grad {
            for input in inputs {
                self.nodes[input.0].read_backward = true;
            }
        }
        self.push(CowArray::from(value), op, needs_grad)
    }

    #[track_caller]
    fn v(&self, var: Var) -> &CowArray<'p, T, IxDyn> {
        let node = &self.nodes[var.0];
        assert!(!node.released, "the value of {var:?} was released");
        &node.value
    }

    fn matrix(&self, var: Var) -> ArrayView2<'_, T> {
        self.v(var)
            .view()
            .into_dimensionality::<Ix2>()
            .expect("a matrix (checked when recorded)")
    }

    /// An owned input; `needs_grad` asks for its gradient (a latent code being optimized).
    pub fn input(&mut self, value: ArrayD<T>, needs_grad: bool) -> Var {
        self.push(CowArray::from(value), Op::Leaf, needs_grad)
    }

    /// A borrowed parameter: no copy, and its gradient is computed.
    pub fn param(&mut self, value: &'p ArrayD<T>) -> Var {
        self.push(CowArray::from(value.view()), Op::Leaf, true)
    }

    /// A borrowed value that needs no gradient (a frozen parameter, a fixed target).
    pub fn constant(&mut self, value: &'p ArrayD<T>) -> Var {
        self.push(CowArray::from(value.view()), Op::Leaf, false)
    }

    /// Matrix product `(m, k) · (k, n)`.
    pub fn matmul(&mut self, a: Var, b: Var) -> Var {
        let (av, bv) = (self.matrix(a), self.matrix(b));
        assert_eq!(av.ncols(), bv.nrows(), "matmul: inner sizes differ");
        let value = matmul::product(av, bv).into_dyn();
        self.derived(value, Op::MatMul(a, b), &[a, b])
    }

    /// Dense layer `x · wᵀ + b`: `x (batch, in)`, `w (out, in)` (PyTorch's layout), `b (out)`.
    pub fn linear(&mut self, x: Var, w: Var, b: Var) -> Var {
        let (xv, wv) = (self.matrix(x), self.matrix(w));
        let bv = self.v(b);
        assert_eq!(
            xv.ncols(),
            wv.ncols(),
            "linear: input width differs from the weight's"
        );
        assert_eq!(
            bv.shape(),
            [wv.nrows()],
            "linear: bias length differs from outputs"
        );
        let mut value = matmul::times_transposed(xv, wv);
        value += &bv
            .view()
            .into_dimensionality::<ndarray::Ix1>()
            .expect("vector");
        self.derived(value.into_dyn(), Op::Linear { x, w, b }, &[x, w, b])
    }

    /// Adds a bias over the last axis.
    pub fn add_bias(&mut self, x: Var, b: Var) -> Var {
        let (xv, bv) = (self.v(x), self.v(b));
        assert_eq!(bv.ndim(), 1, "add_bias: the bias is a vector");
        assert_eq!(
            xv.shape().last(),
            bv.shape().first(),
            "add_bias: lengths differ"
        );
        let value = &xv.view() + &bv.view();
        self.derived(value, Op::AddBias(x, b), &[x, b])
    }

    /// 1-d convolution over time, same padding, stride 1: `x (batch, frames, in)`,
    /// `w (out, in, kernel)` (PyTorch's layout; kernel odd), `b (out)` -> `(batch, frames, out)`.
    pub fn conv1d(&mut self, x: Var, w: Var, b: Var) -> Var {
        let (xv, wv, bv) = self.convolution_operands("conv1d", x, w, b);
        let columns = conv::im2col(xv, wv.dim().2);
        let (batch, frames, _) = xv.dim();
        let mut out = matmul::product(columns.view(), conv::weight_rows(wv).t());
        out += &bv;
        let value = out
            .into_shape_with_order((batch, frames, wv.dim().0))
            .expect("rows are batch x frames")
            .into_dyn();
        let columns = self.kept_for_weight_gradient(w, columns);
        self.derived(value, Op::Conv1d { x, w, b, columns }, &[x, w, b])
    }

    /// `conv1d(upsample2(x), w, b)`, the decoder's upsampling and the convolution after it,
    /// without the upsampled copy: `x (batch, frames, in)` -> `(batch, 2 frames, out)`.
    /// Output frames `2t` and `2t + 1` read the same input frames in pairs, so their kernel's
    /// taps fold onto fewer (5 of 7): one product of 5/7 of the multiply-adds, on an im2col
    /// matrix of 5/14 of the size. The same function; the folded taps' sums round apart.
    pub fn upsample2_conv1d(&mut self, x: Var, w: Var, b: Var) -> Var {
        let (xv, wv, bv) = self.convolution_operands("upsample2_conv1d", x, w, b);
        let (out, _, kernel) = wv.dim();
        let (batch, frames, _) = xv.dim();
        let folded = conv::upsampled_weight(wv);
        let columns = conv::im2col_taps(
            xv,
            conv::upsampled_first(kernel),
            conv::upsampled_taps(kernel),
        );
        // Row (b, t): output frames 2t and 2t + 1 side by side, which is (b, 2t + r) in memory.
        let mut value = matmul::product(columns.view(), folded.t())
            .into_shape_with_order((batch, 2 * frames, out))
            .expect("rows are batch x frames");
        value += &bv;
        let value = value.into_dyn();
        let columns = self.kept_for_weight_gradient(w, columns);
        self.derived(
            value,
            Op::Upsample2Conv1d {
                x,
                w,
                b,
                columns,
                folded,
            },
            &[x, w, b],
        )
    }

    /// A convolution's im2col matrix if `w` will want its gradient, else nothing: dropped
    /// here, its memory serves the next layer's. A forward pass with frozen weights (the
    /// kinematic optimizer's, inference) would otherwise hold every layer's matrix to the end,
    /// 82 MB at batch 32 for the paper's network, which glibc maps afresh for every pass and
    /// gives back after it (measured: a fifth of the forward pass's time went to
    /// page faults).
    fn kept_for_weight_gradient(&self, w: Var, columns: Array2<T>) -> Option<Array2<T>> {
        self.wants(w).then_some(columns)
    }

    /// A convolution's input `(batch, frames, in)`, weight `(out, in, kernel)` and bias
    /// `(out)`, checked to fit one another (`op` names the op in the message).
    fn convolution_operands(
        &self,
        op: &str,
        x: Var,
        w: Var,
        b: Var,
    ) -> (ArrayView3<'_, T>, ArrayView3<'_, T>, ArrayView1<'_, T>) {
        let xv = self
            .v(x)
            .view()
            .into_dimensionality::<Ix3>()
            .unwrap_or_else(|_| panic!("{op}: x is 3-d"));
        let wv = self
            .v(w)
            .view()
            .into_dimensionality::<Ix3>()
            .unwrap_or_else(|_| panic!("{op}: w is 3-d"));
        let bv = self
            .v(b)
            .view()
            .into_dimensionality::<ndarray::Ix1>()
            .unwrap_or_else(|_| panic!("{op}: b is a vector"));
        assert_eq!(
            xv.dim().2,
            wv.dim().1,
            "{op}: input channels differ from the weight's"
        );
        assert_eq!(wv.dim().2 % 2, 1, "{op}: same padding needs an odd kernel");
        assert_eq!(
            bv.len(),
            wv.dim().0,
            "{op}: bias length differs from outputs"
        );
        (xv, wv, bv)
    }

    /// Max-pooling over time by 2: `(batch, frames, c)` -> `(batch, frames / 2, c)`.
    pub fn max_pool2(&mut self, x: Var) -> Var {
        let xv = self
            .v(x)
            .view()
            .into_dimensionality::<Ix3>()
            .expect("max_pool2: x is 3-d");
        let (batch, frames, channels) = xv.dim();
        assert!(frames % 2 == 0, "max_pool2: an even number of frames");
        let xv = xv.as_standard_layout();
        let source = xv.as_slice().expect("standard layout");
        let mut pooled = vec![T::zero(); batch * frames / 2 * channels];
        // Output frame t of a window is the larger of input frames 2t and 2t + 1, channel by
        // channel: one pair of neighbouring rows per output row.
        let pool = |out: &mut [T], pair: &[T], took_second: Option<&mut [bool]>| {
            let (first, second) = pair.split_at(channels);
            for ((o, &a), &b) in out.iter_mut().zip(first).zip(second) {
                *o = if b > a { b } else { a };
            }
            if let Some(took) = took_second {
                for ((t, &a), &b) in took.iter_mut().zip(first).zip(second) {
                    *t = b > a;
                }
            }
        };
        // Which input won is kept only for a gradient to route back.
        let mut took_second = if self.wants(x) {
            vec![false; pooled.len()]
        } else {
            Vec::new()
        };
        {
            use rayon::prelude::*;
            let rows = pooled
                .par_chunks_mut(channels)
                .zip(source.par_chunks(2 * channels));
            if took_second.is_empty() {
                rows.for_each(|(out, pair)| pool(out, pair, None));
            } else {
                rows.zip(took_second.par_chunks_mut(channels))
                    .for_each(|((out, pair), took)| pool(out, pair, Some(took)));
            }
        }
        let value =
            ndarray::Array3::from_shape_vec((batch, frames / 2, channels), pooled).expect("sizes");
        self.derived(value.into_dyn(), Op::MaxPool2 { x, took_second }, &[x])
    }

    /// Nearest-neighbour upsampling over time by 2: `(batch, frames, c)` -> `(batch, 2 frames, c)`.
    pub fn upsample2(&mut self, x: Var) -> Var {
        let xv = self
            .v(x)
            .view()
            .into_dimensionality::<Ix3>()
            .expect("upsample2: x is 3-d");
        let (batch, frames, channels) = xv.dim();
        let mut value = ndarray::Array3::<T>::zeros((batch, 2 * frames, channels));
        value.slice_axis_mut(Axis(1), alternate(0)).assign(&xv);
        value.slice_axis_mut(Axis(1), alternate(1)).assign(&xv);
        self.derived(value.into_dyn(), Op::Upsample2(x), &[x])
    }

    /// max(x, 0).
    pub fn relu(&mut self, x: Var) -> Var {
        let value = self.v(x).mapv(|v| v.max(T::zero()));
        self.derived(value, Op::Relu(x), &[x])
    }

    /// ELU with alpha 1: x above 0, exp(x) - 1 below.
    pub fn elu(&mut self, x: Var) -> Var {
        use rayon::prelude::*;
        let mut value = self.v(x).as_standard_layout().into_owned();
        // exp_m1 is some 10 ns a value: the dense layer's 245,760 outputs at batch 32 are
        // worth both threads.
        value
            .as_slice_mut()
            .expect("standard layout")
            .par_chunks_mut(4096)
            .for_each(|chunk| {
                for v in chunk {
                    if *v <= T::zero() {
                        *v = v.exp_m1();
                    }
                }
            });
        self.derived(value, Op::Elu(x), &[x])
    }

    /// The same values in another shape (row-major order).
    pub fn reshape(&mut self, x: Var, shape: &[usize]) -> Var {
        let value = self
            .v(x)
            .as_standard_layout()
            .into_owned()
            .into_shape_with_order(IxDyn(shape))
            .expect("reshape: the sizes differ");
        self.derived(value, Op::Reshape(x), &[x])
    }

    /// Frames `start .. start + count` of `x (batch, frames, channels)`: a network padded in
    /// time cropped back to its window.
    pub fn frames(&mut self, x: Var, start: usize, count: usize) -> Var {
        let xv = self.v(x);
        assert_eq!(xv.ndim(), 3, "frames: (batch, frames, channels)");
        assert!(
            start + count <= xv.shape()[1],
            "frames: past the last frame"
        );
        let value = xv
            .slice_axis(Axis(1), frames(start, Some(start + count)))
            .to_owned();
        self.derived(value, Op::Frames { x, start }, &[x])
    }

    /// Two matrices side by side: `(n, a)` and `(n, b)` -> `(n, a + b)`.
    pub fn concat(&mut self, a: Var, b: Var) -> Var {
        let value = ndarray::concatenate(Axis(1), &[self.matrix(a), self.matrix(b)])
            .expect("concat: the row counts differ")
            .into_dyn();
        self.derived(value, Op::Concat(a, b), &[a, b])
    }

    /// Elementwise sum of two values of one shape.
    pub fn add(&mut self, a: Var, b: Var) -> Var {
        assert_eq!(self.v(a).shape(), self.v(b).shape(), "add: shapes differ");
        let value = &self.v(a).view() + &self.v(b).view();
        self.derived(value, Op::Add(a, b), &[a, b])
    }

    /// `factor * x`.
    pub fn scale(&mut self, x: Var, factor: T) -> Var {
        let value = self.v(x).mapv(|v| v * factor);
        self.derived(value, Op::Scale(x, factor), &[x])
    }

    /// The sum of all values, as a scalar (shape `[]`).
    pub fn sum(&mut self, x: Var) -> Var {
        let value = ArrayD::from_elem(IxDyn(&[]), self.v(x).sum());
        self.derived(value, Op::Sum(x), &[x])
    }

    /// The mean of all values, as a scalar.
    pub fn mean(&mut self, x: Var) -> Var {
        let v = self.v(x);
        let value = ArrayD::from_elem(IxDyn(&[]), v.sum() / T::from_f64(v.len() as f64));
        self.derived(value, Op::Mean(x), &[x])
    }

    /// mean((a - b)²) over all values, as a scalar.
    pub fn mse(&mut self, a: Var, b: Var) -> Var {
        let (av, bv) = (self.v(a), self.v(b));
        assert_eq!(av.shape(), bv.shape(), "mse: shapes differ");
        let total = ndarray::Zip::from(av)
            .and(bv)
            .fold(T::zero(), |acc, &p, &q| acc + (p - q) * (p - q));
        let value = ArrayD::from_elem(IxDyn(&[]), total / T::from_f64(av.len() as f64));
        self.derived(value, Op::MeanSquaredError(a, b), &[a, b])
    }

    /// [`Tape::mse`] of `a` and `b (batch, frames, channels)` over each window's first
    /// `real[w]` frames: the mean of the squares there, the frames after left out (a short
    /// clip padded to a window). With every window whole it is `mse`, to the bit (the same
    /// squares summed in the same order).
    pub fn mse_over_frames(&mut self, a: Var, b: Var, real: &[usize]) -> Var {
        let (av, bv) = (self.v(a), self.v(b));
        assert_eq!(av.shape(), bv.shape(), "mse: shapes differ");
        let (av, bv) = (
            av.view()
                .into_dimensionality::<Ix3>()
                .expect("mse_over_frames: 3-d"),
            bv.view()
                .into_dimensionality::<Ix3>()
                .expect("mse_over_frames: 3-d"),
        );
        let (batch, count, channels) = av.dim();
        check_real(real, batch, count);
        let mut total = T::zero();
        for (w, &r) in real.iter().enumerate() {
            let (av, bv) = (av.view(), bv.view());
            let (p, q) = (
                av.index_axis_move(Axis(0), w)
                    .slice_axis_move(Axis(0), frames(0, Some(r))),
                bv.index_axis_move(Axis(0), w)
                    .slice_axis_move(Axis(0), frames(0, Some(r))),
            );
            total = ndarray::Zip::from(&p)
                .and(&q)
                .fold(total, |acc, &p, &q| acc + (p - q) * (p - q));
        }
        let n = real.iter().sum::<usize>() * channels;
        let value = ArrayD::from_elem(IxDyn(&[]), total / T::from_f64(n as f64));
        let real = real.to_vec();
        self.derived(
            value,
            Op::MeanSquaredErrorOverFrames { a, b, real },
            &[a, b],
        )
    }

    /// The temporal smoothness term: mean over batch, frames 1.. and channels of
    /// (x_t - x_{t-1})², for `x (batch, frames, channels)`.
    pub fn smoothness(&mut self, x: Var) -> Var {
        let shape = self.v(x).shape().to_vec();
        assert_eq!(shape.len(), 3, "smoothness: x is 3-d");
        self.smoothness_over_frames(x, &vec![shape[1]; shape[0]])
    }

    /// [`Tape::smoothness`] over each window's first `real[w]` frames (its pairs of frames
    /// both among them).
    pub fn smoothness_over_frames(&mut self, x: Var, real: &[usize]) -> Var {
        let xv = self
            .v(x)
            .view()
            .into_dimensionality::<Ix3>()
            .expect("smoothness: x is 3-d");
        let (batch, count, channels) = xv.dim();
        assert!(count >= 2, "smoothness: at least two frames");
        check_real(real, batch, count);
        assert!(
            real.iter().all(|&r| r >= 2),
            "smoothness: at least two real frames"
        );
        let mut total = T::zero();
        for (w, &r) in real.iter().enumerate() {
            let window = xv.index_axis(Axis(0), w);
            let later = window.slice_axis(Axis(0), frames(1, Some(r)));
            let earlier = window.slice_axis(Axis(0), frames(0, Some(r - 1)));
            total = ndarray::Zip::from(&later)
                .and(&earlier)
                .fold(total, |acc, &p, &q| acc + (p - q) * (p - q));
        }
        let n = real.iter().map(|r| r - 1).sum::<usize>() * channels;
        let value = ArrayD::from_elem(IxDyn(&[]), total / T::from_f64(n as f64));
        let real = real.to_vec();
        self.derived(value, Op::Smoothness { x, real }, &[x])
    }

    /// The gradient of the scalar `output` with respect to every value that needs one.
    pub fn backward(&self, output: Var) -> Gradients<T> {
        self.backward_reusing(output, Gradients::empty())
    }

    /// [`Tape::backward`] writing the dense layers' weight gradients into the buffers of
    /// `spare` (the gradients of an earlier pass over the same graph, as [`Gradients::put`]
    /// left them). The paper's dense gradient is 236 MB: a fresh one every step is 57,000
    /// pages to fault in (perf showed a quarter of a step spent in the kernel on page faults
    /// and TLB shootdowns; the step's time with reuse was within the benchmark's noise).
    pub fn backward_reusing(&self, output: Var, spare: Gradients<T>) -> Gradients<T> {
        assert_eq!(self.v(output).len(), 1, "backward: the output is a scalar");
        let seed = ArrayD::from_elem(self.v(output).raw_dim(), T::one());
        self.reverse(output, seed, spare.grads)
    }

    /// The vector-Jacobian product: the gradient of `sum(seed * output)`.
    pub fn backward_with(&self, output: Var, seed: ArrayD<T>) -> Gradients<T> {
        self.reverse(output, seed, Vec::new())
    }

    fn reverse(
        &self,
        output: Var,
        seed: ArrayD<T>,
        mut spare: Vec<Option<ArrayD<T>>>,
    ) -> Gradients<T> {
        assert_eq!(
            seed.shape(),
            self.v(output).shape(),
            "backward: seed shape differs"
        );
        let mut grads: Vec<Option<ArrayD<T>>> = (0..self.nodes.len()).map(|_| None).collect();
        grads[output.0] = Some(seed);
        for index in (0..=output.0).rev() {
            let node = &self.nodes[index];
            if !node.needs_grad {
                grads[index] = None;
                continue;
            }
            let Some(grad) = grads[index].take() else {
                continue;
            };
            if let Op::Leaf = node.op {
                grads[index] = Some(grad);
                continue;
            }
            self.propagate(&node.op, &node.value, grad, &mut grads, &mut spare);
        }
        Gradients { grads }
    }

    fn wants(&self, var: Var) -> bool {
        self.nodes[var.0].needs_grad
    }

    fn propagate(
        &self,
        op: &Op<T>,
        value: &CowArray<'p, T, IxDyn>,
        grad: ArrayD<T>,
        grads: &mut [Option<ArrayD<T>>],
        spare: &mut [Option<ArrayD<T>>],
    ) {
        let mut give = |var: Var, g: ArrayD<T>| {
            if !self.wants(var) {
                return;
            }
            // Products may come back column-major; gradients leave in row-major order.
            let g = if g.is_standard_layout() {
                g
            } else {
                g.as_standard_layout().into_owned()
            };
            match &mut grads[var.0] {
                Some(existing) => *existing += &g,
                slot => *slot = Some(g),
            }
        };
        let as_matrix = |g: &ArrayD<T>| {
            g.view()
                .into_dimensionality::<Ix2>()
                .expect("gradient of a matrix")
                .to_owned()
        };
        match *op {
            Op::Leaf => unreachable!("leaves are kept, not propagated"),
            Op::MatMul(a, b) => {
                let g = as_matrix(&grad);
                if self.wants(a) {
                    give(a, matmul::product(g.view(), self.matrix(b).t()).into_dyn());
                }
                if self.wants(b) {
                    give(b, matmul::product(self.matrix(a).t(), g.view()).into_dyn());
                }
            }
            Op::Linear { x, w, b } => {
                let g = as_matrix(&grad);
                if self.wants(x) {
                    // g · w = g · (wᵀ)ᵀ.
                    let gx = matmul::times_transposed(g.view(), self.matrix(w).t());
                    give(x, gx.into_dyn());
                }
                if self.wants(w) {
                    // Written straight into row-major order: `dot` would return this
                    // 59 M-value matrix column-major, and reordering it costs more than the product.
                    let xv = self.matrix(x);
                    let shape = (g.ncols(), xv.ncols());
                    let mut gw = spare
                        .get_mut(w.0)
                        .and_then(Option::take)
                        .and_then(|a| a.into_dimensionality::<Ix2>().ok())
                        .filter(|a| a.dim() == shape && a.is_standard_layout())
                        .unwrap_or_else(|| Array2::<T>::zeros(shape));
                    // beta = 0: the product overwrites whatever the buffer held.
                    matmul::product_into(T::one(), g.t(), xv, T::zero(), gw.view_mut());
                    give(w, gw.into_dyn());
                }
                if self.wants(b) {
                    give(b, g.sum_axis(Axis(0)).into_dyn());
                }
            }
            Op::AddBias(x, b) => {
                if self.wants(b) {
                    let channels = grad.shape().last().copied().unwrap_or(1);
                    let rows = grad.len() / channels.max(1);
                    let flat = grad
                        .view()
                        .into_shape_with_order((rows, channels))
                        .expect("standard layout");
                    give(b, flat.sum_axis(Axis(0)).into_dyn());
                }
                give(x, grad);
            }
            Op::Conv1d {
                x,
                w,
                b,
                ref columns,
            } => {
                let (batch, frames, out_channels) = grad
                    .view()
                    .into_dimensionality::<Ix3>()
                    .expect("conv output is 3-d")
                    .dim();
                let g = grad
                    .into_shape_with_order((batch * frames, out_channels))
                    .expect("standard layout");
                let wv = self.v(w).view().into_dimensionality::<Ix3>().expect("3-d");
                if let Some(columns) = columns {
                    // gᵀ · columns is (out, in * k): PyTorch's layout, written row-major.
                    let mut weight_grad = Array2::<T>::zeros((out_channels, columns.ncols()));
                    matmul::product_into(
                        T::one(),
                        g.t(),
                        columns.view(),
                        T::zero(),
                        weight_grad.view_mut(),
                    );
                    let weight_grad = weight_grad
                        .into_shape_with_order(wv.dim())
                        .expect("same size");
                    give(w, weight_grad.into_dyn());
                }
                if self.wants(b) {
                    give(b, g.sum_axis(Axis(0)).into_dyn());
                }
                if self.wants(x) {
                    let column_grad = matmul::product(g.view(), conv::weight_rows(wv));
                    let in_channels = wv.dim().1;
                    give(
                        x,
                        conv::col2im(column_grad.view(), batch, frames, in_channels).into_dyn(),
                    );
                }
            }
            Op::Upsample2Conv1d {
                x,
                w,
                b,
                ref columns,
                ref folded,
            } => {
                let (batch, frames2, out) = grad
                    .view()
                    .into_dimensionality::<Ix3>()
                    .expect("output is 3-d")
                    .dim();
                let frames = frames2 / 2;
                let (_, in_channels, kernel) = self
                    .v(w)
                    .view()
                    .into_dimensionality::<Ix3>()
                    .expect("3-d")
                    .dim();
                // Row (b, t): the gradients of output frames 2t and 2t + 1.
                let g = grad
                    .into_shape_with_order((batch * frames, 2 * out))
                    .expect("standard layout");
                if let Some(columns) = columns {
                    let folded_grad = matmul::product(g.t(), columns.view());
                    let weight_grad = conv::upsampled_weight_gradient(
                        folded_grad.view(),
                        out,
                        in_channels,
                        kernel,
                    );
                    give(w, weight_grad.into_dyn());
                }
                if self.wants(b) {
                    let by_frame = g
                        .view()
                        .into_shape_with_order((batch * frames2, out))
                        .expect("standard layout");
                    give(b, by_frame.sum_axis(Axis(0)).into_dyn());
                }
                if self.wants(x) {
                    let column_grad = matmul::product(g.view(), folded.view());
                    give(
                        x,
                        conv::col2im_taps(
                            column_grad.view(),
                            batch,
                            frames,
                            in_channels,
                            conv::upsampled_first(kernel),
                        )
                        .into_dyn(),
                    );
                }
            }
            Op::MaxPool2 { x, ref took_second } => {
                let g = grad.into_dimensionality::<Ix3>().expect("3-d");
                let (batch, half, channels) = g.dim();
                let mut gx = ndarray::Array3::<T>::zeros((batch, 2 * half, channels));
                for (((b, t, c), &gv), &second) in g.indexed_iter().zip(took_second) {
                    gx[(b, 2 * t + usize::from(second), c)] = gv;
                }
                give(x, gx.into_dyn());
            }
            Op::Upsample2(x) => {
                let g = grad.into_dimensionality::<Ix3>().expect("3-d");
                let gx =
                    &g.slice_axis(Axis(1), alternate(0)) + &g.slice_axis(Axis(1), alternate(1));
                give(x, gx.into_dyn());
            }
            Op::Relu(x) => {
                let mut g = grad;
                ndarray::Zip::from(&mut g).and(value).for_each(|g, &y| {
                    if y <= T::zero() {
                        *g = T::zero();
                    }
                });
                give(x, g);
            }
            Op::Elu(x) => {
                let mut g = grad;
                // Below zero, d/dx (exp(x) - 1) = exp(x) = y + 1.
                ndarray::Zip::from(&mut g).and(value).for_each(|g, &y| {
                    if y <= T::zero() {
                        *g = *g * (y + T::one());
                    }
                });
                give(x, g);
            }
            Op::Reshape(x) => {
                let shape = self.v(x).raw_dim();
                give(x, grad.into_shape_with_order(shape).expect("same size"));
            }
            Op::Frames { x, start } => {
                let mut g = ArrayD::zeros(self.v(x).raw_dim());
                let count = grad.shape()[1];
                g.slice_axis_mut(Axis(1), frames(start, Some(start + count)))
                    .assign(&grad);
                give(x, g);
            }
            Op::Concat(a, b) => {
                let g = as_matrix(&grad);
                let split = self.matrix(a).ncols();
                give(
                    a,
                    g.slice_axis(Axis(1), frames(0, Some(split)))
                        .to_owned()
                        .into_dyn(),
                );
                give(
                    b,
                    g.slice_axis(Axis(1), frames(split, None))
                        .to_owned()
                        .into_dyn(),
                );
            }
            Op::Add(a, b) => {
                give(a, grad.clone());
                give(b, grad);
            }
            Op::Scale(x, factor) => give(x, grad.mapv(|g| g * factor)),
            Op::Sum(x) => {
                let g = grad.first().copied().expect("scalar");
                give(x, ArrayD::from_elem(self.v(x).raw_dim(), g));
            }
            Op::Mean(x) => {
                let n = T::from_f64(self.v(x).len() as f64);
                let g = grad.first().copied().expect("scalar") / n;
                give(x, ArrayD::from_elem(self.v(x).raw_dim(), g));
            }
            Op::MeanSquaredError(a, b) => {
                let n = T::from_f64(self.v(a).len() as f64);
                let factor = grad.first().copied().expect("scalar") * T::from_f64(2.0) / n;
                let diff = (&self.v(a).view() - &self.v(b).view()).mapv(|d| d * factor);
                if self.wants(b) {
                    give(b, diff.mapv(|d| -d));
                }
                give(a, diff);
            }
            Op::MeanSquaredErrorOverFrames { a, b, ref real } => {
                let channels = self.v(a).shape()[2];
                let n = T::from_f64((real.iter().sum::<usize>() * channels) as f64);
                let factor = grad.first().copied().expect("scalar") * T::from_f64(2.0) / n;
                let mut diff = (&self.v(a).view() - &self.v(b).view()).mapv(|d| d * factor);
                for (w, &r) in real.iter().enumerate() {
                    diff.index_axis_mut(Axis(0), w)
                        .slice_axis_mut(Axis(0), frames(r, None))
                        .fill(T::zero());
                }
                if self.wants(b) {
                    give(b, diff.mapv(|d| -d));
                }
                give(a, diff);
            }
            Op::Smoothness { x, ref real } => {
                let xv = self.v(x).view().into_dimensionality::<Ix3>().expect("3-d");
                let channels = xv.dim().2;
                let n = T::from_f64((real.iter().map(|r| r - 1).sum::<usize>() * channels) as f64);
                let factor = grad.first().copied().expect("scalar") * T::from_f64(2.0) / n;
                let mut gx = ndarray::Array3::<T>::zeros(xv.dim());
                for (w, &r) in real.iter().enumerate() {
                    let window = xv.index_axis(Axis(0), w);
                    let diff = (&window.slice_axis(Axis(0), frames(1, Some(r)))
                        - &window.slice_axis(Axis(0), frames(0, Some(r - 1))))
                        .mapv(|d| d * factor);
                    let mut g = gx.index_axis_mut(Axis(0), w);
                    let mut later = g.slice_axis_mut(Axis(0), frames(1, Some(r)));
                    later += &diff;
                    let mut earlier = g.slice_axis_mut(Axis(0), frames(0, Some(r - 1)));
                    earlier -= &diff;
                }
                give(x, gx.into_dyn());
            }
        }
    }
}
