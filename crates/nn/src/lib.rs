//! The paper's network (docs/model.md §5) on the CPU: forward, backward and Adam. The linear
//! layers run on the `gemm` crate's SGEMM kernels; the small convolution and Adam are direct
//! loops, compiled for each SIMD instruction set and picked at run time (`multiversion`).
//!
//! `Conv2d(4->C, 2x2, stride 1) + ReLU -> flatten C*400 -> Linear H + ReLU -> Linear H +
//! ReLU -> Linear out`, with the paper's widths C = 4 and H = 200 unless [`Widths`] says
//! otherwise. The policy uses `out = 9` (softmax applied by the caller, or inside the exported
//! ONNX graph), the value net `out = 1`. Weights use PyTorch's layouts (conv `[out, in, kh,
//! kw]`, linear `[out, in]`), so the ONNX export is a direct copy.

use rand::Rng;
use serde::{Deserialize, Serialize};

/// Input channels.
pub const IN_CHANNELS: usize = 4;
/// Input side (C_input).
pub const IN_SIDE: usize = 21;
/// Floats per input sample.
pub const IN_LEN: usize = IN_CHANNELS * IN_SIDE * IN_SIDE;
/// Conv kernel side.
pub const KERNEL: usize = 2;
/// Conv output side.
pub const CONV_SIDE: usize = IN_SIDE - KERNEL + 1;
/// Actions (policy outputs).
pub const ACTIONS: usize = 9;

/// A batch of network inputs: float samples, or compact samples that the first layer turns
/// into floats one at a time (in a buffer that stays in the L1 cache), so a batch can be kept
/// in fewer bytes than its floats.
#[derive(Clone, Copy)]
pub enum Inputs<'a> {
    /// `IN_LEN` floats per sample, NCHW.
    Dense(&'a [f32]),
    /// `len` values per sample, each turned into its `IN_LEN` floats by `expand`.
    Compact {
        /// The samples, one after the other.
        samples: &'a [u16],
        /// Values per sample.
        len: usize,
        /// Writes a sample's floats.
        expand: fn(&[u16], &mut [f32]),
    },
}

impl<'a> Inputs<'a> {
    /// How many samples the batch holds.
    pub fn samples(&self) -> usize {
        match *self {
            Self::Dense(x) => x.len() / IN_LEN,
            Self::Compact { samples, len, .. } => samples.len() / len,
        }
    }

    /// Whether the batch is a whole number of samples.
    fn is_whole(&self) -> bool {
        match *self {
            Self::Dense(x) => x.len() % IN_LEN == 0,
            Self::Compact { samples, len, .. } => len > 0 && samples.len() % len == 0,
        }
    }

    /// Samples `start..start + n`.
    pub fn range(&self, start: usize, n: usize) -> Inputs<'a> {
        match *self {
            Self::Dense(x) => Self::Dense(&x[start * IN_LEN..(start + n) * IN_LEN]),
            Self::Compact {
                samples,
                len,
                expand,
            } => Self::Compact {
                samples: &samples[start * len..(start + n) * len],
                len,
                expand,
            },
        }
    }

    /// Writes sample `i`'s floats into `out` (`IN_LEN`).
    pub fn copy_sample(&self, i: usize, out: &mut [f32]) {
        match *self {
            Self::Dense(x) => out.copy_from_slice(&x[i * IN_LEN..(i + 1) * IN_LEN]),
            Self::Compact {
                samples,
                len,
                expand,
            } => expand(&samples[i * len..(i + 1) * len], out),
        }
    }

    /// Sample `i`'s floats: borrowed, or written into `buf` ([`Self::copy_sample`]).
    pub fn sample<'b>(&'b self, i: usize, buf: &'b mut [f32]) -> &'b [f32] {
        match *self {
            Self::Dense(x) => &x[i * IN_LEN..(i + 1) * IN_LEN],
            Self::Compact { .. } => {
                self.copy_sample(i, &mut buf[..IN_LEN]);
                &buf[..IN_LEN]
            }
        }
    }
}

/// The network's widths: conv output channels and hidden units of the two hidden layers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Widths {
    /// Conv output channels (the paper: 4).
    pub conv_channels: usize,
    /// Units of each hidden layer (the paper: 200).
    pub hidden: usize,
}

impl Widths {
    /// The paper's network (Table 1): 4 conv channels, 200 hidden units.
    pub const PAPER: Widths = Widths {
        conv_channels: 4,
        hidden: 200,
    };
    /// Accepted conv channels.
    pub const CONV_CHANNELS: std::ops::RangeInclusive<usize> = 1..=64;
    /// Accepted hidden units.
    pub const HIDDEN: std::ops::RangeInclusive<usize> = 1..=2048;

    /// Widths of `conv_channels` and `hidden`, if both are in their ranges; otherwise the
    /// field (`conv_channels` or `hidden`) and its range.
    pub fn new(conv_channels: usize, hidden: usize) -> Result<Self, String> {
        let w = Widths {
            conv_channels,
            hidden,
        };
        w.validate().map(|()| w)
    }

    /// The first width outside its range: the field's name, its value and what is allowed.
    pub fn out_of_range(&self) -> Option<(&'static str, usize, String)> {
        [
            ("conv_channels", self.conv_channels, Self::CONV_CHANNELS),
            ("hidden", self.hidden, Self::HIDDEN),
        ]
        .into_iter()
        .find(|(_, value, range)| !range.contains(value))
        .map(|(field, value, range)| {
            let allowed = format!("must be in {}..={}", range.start(), range.end());
            (field, value, allowed)
        })
    }

    /// Checks both widths against their ranges; the error names the field.
    pub fn validate(&self) -> Result<(), String> {
        match self.out_of_range() {
            Some((field, value, allowed)) => Err(format!("{field} = {value}: {allowed}")),
            None => Ok(()),
        }
    }

    /// Floats of the flattened conv output.
    pub fn flat(&self) -> usize {
        self.conv_channels * CONV_SIDE * CONV_SIDE
    }
}

impl Default for Widths {
    fn default() -> Self {
        Self::PAPER
    }
}

impl std::fmt::Display for Widths {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} conv channels, {} hidden units",
            self.conv_channels, self.hidden
        )
    }
}

/// The weights of one network, or a gradient / Adam moment of the same shape.
#[derive(Clone, Debug, PartialEq)]
pub struct Net {
    /// Conv channels and hidden units.
    pub widths: Widths,
    /// Output width (9 for the policy, 1 for the value net).
    pub out: usize,
    /// `[conv_channels, IN_CHANNELS, KERNEL, KERNEL]`.
    pub conv_w: Vec<f32>,
    /// `[conv_channels]`.
    pub conv_b: Vec<f32>,
    /// `[hidden, flat]`.
    pub fc1_w: Vec<f32>,
    /// `[hidden]`.
    pub fc1_b: Vec<f32>,
    /// `[hidden, hidden]`.
    pub fc2_w: Vec<f32>,
    /// `[hidden]`.
    pub fc2_b: Vec<f32>,
    /// `[out, hidden]`.
    pub fc3_w: Vec<f32>,
    /// `[out]`.
    pub fc3_b: Vec<f32>,
}

/// Names and shapes of the tensors of a net of `widths` with `out` outputs, in
/// [`Net::tensors`] order.
pub fn tensor_shapes(widths: Widths, out: usize) -> [(&'static str, Vec<usize>); 8] {
    let Widths {
        conv_channels: c,
        hidden: h,
    } = widths;
    [
        ("conv.weight", vec![c, IN_CHANNELS, KERNEL, KERNEL]),
        ("conv.bias", vec![c]),
        ("fc1.weight", vec![h, widths.flat()]),
        ("fc1.bias", vec![h]),
        ("fc2.weight", vec![h, h]),
        ("fc2.bias", vec![h]),
        ("fc3.weight", vec![out, h]),
        ("fc3.bias", vec![out]),
    ]
}

impl Net {
    /// All zeros (a gradient accumulator or an Adam moment), of `widths` with `out` outputs.
    pub fn zeros(widths: Widths, out: usize) -> Self {
        let [conv_w, conv_b, fc1_w, fc1_b, fc2_w, fc2_b, fc3_w, fc3_b] =
            tensor_shapes(widths, out).map(|(_, shape)| vec![0.0; shape.iter().product()]);
        Self {
            widths,
            out,
            conv_w,
            conv_b,
            fc1_w,
            fc1_b,
            fc2_w,
            fc2_b,
            fc3_w,
            fc3_b,
        }
    }

    /// Zeros of this net's shape.
    pub fn zeros_like(&self) -> Self {
        Self::zeros(self.widths, self.out)
    }

    /// PyTorch's default initialisation: weights and biases uniform in
    /// `+-1/sqrt(fan_in)`.
    pub fn init(widths: Widths, out: usize, rng: &mut impl Rng) -> Self {
        let mut n = Self::zeros(widths, out);
        let taps = IN_CHANNELS * KERNEL * KERNEL;
        let (flat, hidden) = (widths.flat(), widths.hidden);
        let fans = [taps, taps, flat, flat, hidden, hidden, hidden, hidden];
        for (t, fan) in n.tensors_mut().into_iter().zip(fans) {
            let bound = 1.0 / (fan as f32).sqrt();
            for v in t.iter_mut() {
                *v = rng.random_range(-bound..bound);
            }
        }
        n
    }

    /// The tensors in [`tensor_shapes`] order.
    pub fn tensors(&self) -> [&[f32]; 8] {
        [
            &self.conv_w,
            &self.conv_b,
            &self.fc1_w,
            &self.fc1_b,
            &self.fc2_w,
            &self.fc2_b,
            &self.fc3_w,
            &self.fc3_b,
        ]
    }

    /// The tensors, mutably, in [`tensor_shapes`] order.
    pub fn tensors_mut(&mut self) -> [&mut Vec<f32>; 8] {
        [
            &mut self.conv_w,
            &mut self.conv_b,
            &mut self.fc1_w,
            &mut self.fc1_b,
            &mut self.fc2_w,
            &mut self.fc2_b,
            &mut self.fc3_w,
            &mut self.fc3_b,
        ]
    }

    /// The element-wise mean of `nets` (weight averaging along a training run); `None` when
    /// `nets` is empty or their shapes differ.
    pub fn mean(nets: &[&Net]) -> Option<Net> {
        let share = 1.0 / nets.len() as f32;
        let weighted: Vec<(&Net, f32)> = nets.iter().map(|&n| (n, share)).collect();
        Net::weighted_sum(&weighted)
    }

    /// The element-wise sum of each net times its weight (with weights summing to 1, a
    /// weighted mean: a net interpolated towards another); `None` when `nets` is empty or
    /// their shapes differ.
    pub fn weighted_sum(nets: &[(&Net, f32)]) -> Option<Net> {
        let (first, _) = nets.first()?;
        if nets
            .iter()
            .any(|(n, _)| n.out != first.out || n.widths != first.widths)
        {
            return None;
        }
        let mut sum = first.zeros_like();
        for &(n, w) in nets {
            for (acc, t) in sum.tensors_mut().into_iter().zip(n.tensors()) {
                for (a, &v) in acc.iter_mut().zip(t) {
                    *a += w * v;
                }
            }
        }
        Some(sum)
    }

    /// Sets every value to zero.
    pub fn fill_zero(&mut self) {
        for t in self.tensors_mut() {
            t.fill(0.0);
        }
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.tensors().iter().map(|t| t.len()).sum()
    }

    /// Whether the net has no parameters (never).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Forward pass of `batch` samples (`obs`: `batch * IN_LEN`); the outputs (pre-softmax
    /// for the policy) are in `ws.output()`, the activations stay in `ws` for
    /// [`Self::backward`].
    pub fn forward(&self, obs: &[f32], batch: usize, ws: &mut Workspace) {
        self.forward_inputs(Inputs::Dense(obs), batch, ws);
    }

    /// [`Self::forward`] of `batch` samples in either form ([`Inputs`]).
    pub fn forward_inputs(&self, obs: Inputs, batch: usize, ws: &mut Workspace) {
        assert!(
            obs.is_whole() && obs.samples() == batch,
            "obs must hold batch samples of 4 x 21 x 21"
        );
        let (flat, hidden) = (self.widths.flat(), self.widths.hidden);
        ws.resize(batch, self.widths, self.out);
        conv_relu(&self.conv_w, &self.conv_b, obs, batch, &mut ws.conv);
        linear(
            &ws.conv,
            batch,
            flat,
            &self.fc1_w,
            &self.fc1_b,
            hidden,
            &mut ws.h1,
        );
        relu(&mut ws.h1);
        linear(
            &ws.h1,
            batch,
            hidden,
            &self.fc2_w,
            &self.fc2_b,
            hidden,
            &mut ws.h2,
        );
        relu(&mut ws.h2);
        linear(
            &ws.h2,
            batch,
            hidden,
            &self.fc3_w,
            &self.fc3_b,
            self.out,
            &mut ws.out,
        );
    }

    /// Adds to `grad` the gradient of the loss whose derivative with respect to the outputs
    /// of the last [`Self::forward`] (whose input was `obs` and whose activations `ws` holds)
    /// is `d_out` (`batch * out`).
    pub fn backward(&self, obs: &[f32], d_out: &[f32], ws: &mut Workspace, grad: &mut Net) {
        let batch = ws.batch;
        assert_eq!(
            obs.len(),
            batch * IN_LEN,
            "obs must be the last forward's input"
        );
        assert_eq!(d_out.len(), batch * self.out);
        assert!(
            grad.widths == self.widths && grad.out == self.out,
            "grad must have the net's shape"
        );
        let (flat, hidden) = (self.widths.flat(), self.widths.hidden);
        // fc3
        linear_backward(
            d_out,
            &ws.h2,
            batch,
            hidden,
            self.out,
            &self.fc3_w,
            &mut grad.fc3_w,
            &mut grad.fc3_b,
            Some(&mut ws.d_h2),
        );
        relu_backward(&ws.h2, &mut ws.d_h2);
        linear_backward(
            &ws.d_h2,
            &ws.h1,
            batch,
            hidden,
            hidden,
            &self.fc2_w,
            &mut grad.fc2_w,
            &mut grad.fc2_b,
            Some(&mut ws.d_h1),
        );
        relu_backward(&ws.h1, &mut ws.d_h1);
        linear_backward(
            &ws.d_h1,
            &ws.conv,
            batch,
            flat,
            hidden,
            &self.fc1_w,
            &mut grad.fc1_w,
            &mut grad.fc1_b,
            Some(&mut ws.d_conv),
        );
        relu_backward(&ws.conv, &mut ws.d_conv);
        conv_backward(obs, &ws.d_conv, batch, &mut grad.conv_w, &mut grad.conv_b);
    }
}

/// Activations and their gradients for one batch, reused between calls.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    batch: usize,
    conv: Vec<f32>,
    h1: Vec<f32>,
    h2: Vec<f32>,
    out: Vec<f32>,
    d_conv: Vec<f32>,
    d_h1: Vec<f32>,
    d_h2: Vec<f32>,
}

impl Workspace {
    fn resize(&mut self, batch: usize, widths: Widths, out: usize) {
        let (flat, hidden) = (widths.flat(), widths.hidden);
        self.batch = batch;
        self.conv.resize(batch * flat, 0.0);
        self.h1.resize(batch * hidden, 0.0);
        self.h2.resize(batch * hidden, 0.0);
        self.out.resize(batch * out, 0.0);
        self.d_conv.resize(batch * flat, 0.0);
        self.d_h1.resize(batch * hidden, 0.0);
        self.d_h2.resize(batch * hidden, 0.0);
    }

    /// Outputs of the last forward pass, `batch * out`.
    pub fn output(&self) -> &[f32] {
        &self.out
    }
}

/// Output positions of one channel in the layout the convolution computes in: row `h` and
/// column `w` at `h * IN_SIDE + w`, so that every kernel tap reads the input plane at one
/// fixed offset. Column `CONV_SIDE` of each row is padding (dropped, or given a zero gradient).
const WIDE: usize = CONV_SIDE * IN_SIDE;
/// Lanes of the convolution's accumulators: a fixed width, so the results are the same on
/// every instruction set (no reduction order depends on the vector width).
const LANES: usize = 16;
/// Full lane chunks of `WIDE`; the rest (`WIDE % LANES` positions, the last of them padding) is
/// done one by one.
const CHUNKS: usize = WIDE / LANES;
/// Kernel taps per output channel.
const TAPS: usize = IN_CHANNELS * KERNEL * KERNEL;
/// Output channels computed together (every tap's input is loaded once for a group); the
/// last group of a width that is not a multiple is padded with zero weights.
const GROUP: usize = 4;
/// Output positions per channel.
const PLANE: usize = CONV_SIDE * CONV_SIDE;
/// Groups of the widest accepted convolution.
const MAX_GROUPS: usize = Widths::CONV_CHANNELS.end().div_ceil(GROUP);

/// Input offset of tap `(ic, kh, kw)` (index `(ic * KERNEL + kh) * KERNEL + kw`) from an
/// output position in the `WIDE` layout.
const fn tap_offset(tap: usize) -> usize {
    let (ic, kh, kw) = (tap / (KERNEL * KERNEL), tap / KERNEL % KERNEL, tap % KERNEL);
    ic * IN_SIDE * IN_SIDE + kh * IN_SIDE + kw
}

/// The channels `GROUP * g ..` of group `g` of a width of `channels`: how many are real.
fn group_len(g: usize, channels: usize) -> usize {
    GROUP.min(channels - g * GROUP)
}

/// `y_b = relu(conv(x_b, W) + b)` per sample, in NCHW order, computed directly (16 lanes of
/// output positions at a time, every tap's input loaded once for a group of output channels).
/// The channel count is `b.len()`.
#[multiversion::multiversion(targets = "simd")]
fn conv_relu(w: &[f32], b: &[f32], obs: Inputs, batch: usize, out: &mut [f32]) {
    let channels = b.len();
    assert!(w.len() == channels * TAPS && out.len() >= batch * channels * PLANE);
    let groups = channels.div_ceil(GROUP);
    assert!(
        groups <= MAX_GROUPS,
        "at most {} conv channels",
        Widths::CONV_CHANNELS.end()
    );
    // Weights and biases by group, tap-major, zero for the padding channels (on the stack:
    // this runs at every rollout step).
    let mut wg = [[0.0f32; GROUP]; MAX_GROUPS * TAPS];
    let mut bg = [[0.0f32; GROUP]; MAX_GROUPS];
    for oc in 0..channels {
        let (g, j) = (oc / GROUP, oc % GROUP);
        bg[g][j] = b[oc];
        for tap in 0..TAPS {
            wg[g * TAPS + tap][j] = w[oc * TAPS + tap];
        }
    }
    let mut wide = [[0.0f32; WIDE]; GROUP];
    let mut expanded = [0.0f32; IN_LEN];
    for (i, y) in out
        .chunks_exact_mut(channels * PLANE)
        .take(batch)
        .enumerate()
    {
        let x = obs.sample(i, &mut expanded);
        for g in 0..groups {
            let (wg, bias) = (&wg[g * TAPS..(g + 1) * TAPS], bg[g]);
            for q in (0..CHUNKS).map(|c| c * LANES) {
                let mut acc = [[0.0f32; LANES]; GROUP];
                for (a, &bias) in acc.iter_mut().zip(&bias) {
                    *a = [bias; LANES];
                }
                for (tap, wv) in wg.iter().enumerate() {
                    let off = tap_offset(tap) + q;
                    let xs: &[f32; LANES] = x[off..off + LANES].try_into().expect("16 lanes");
                    for (a, &wv) in acc.iter_mut().zip(wv) {
                        for (a, &xv) in a.iter_mut().zip(xs) {
                            *a += wv * xv;
                        }
                    }
                }
                for (plane, a) in wide.iter_mut().zip(&acc) {
                    plane[q..q + LANES].copy_from_slice(a);
                }
            }
            // The last real positions (the row's padding column, at WIDE - 1, is never read).
            for q in CHUNKS * LANES..WIDE - 1 {
                for (j, plane) in wide.iter_mut().enumerate() {
                    let mut a = bias[j];
                    for (tap, wv) in wg.iter().enumerate() {
                        a += wv[j] * x[tap_offset(tap) + q];
                    }
                    plane[q] = a;
                }
            }
            let real = group_len(g, channels);
            let y = &mut y[g * GROUP * PLANE..(g * GROUP + real) * PLANE];
            for (plane, y) in wide.iter().zip(y.chunks_exact_mut(PLANE)) {
                for (src, dst) in plane
                    .chunks_exact(IN_SIDE)
                    .zip(y.chunks_exact_mut(CONV_SIDE))
                {
                    for (d, &s) in dst.iter_mut().zip(src) {
                        *d = s.max(0.0);
                    }
                }
            }
        }
    }
}

/// `d_W += sum_b sum_positions dY_b x_b(shifted by the tap)`, `d_b += sum of dY`, computed
/// directly in 16 lanes per (channel, tap), summed in a fixed order. The channel count is
/// `d_b.len()`.
#[multiversion::multiversion(targets = "simd")]
fn conv_backward(obs: &[f32], d_y: &[f32], batch: usize, d_w: &mut [f32], d_b: &mut [f32]) {
    let channels = d_b.len();
    assert!(d_w.len() == channels * TAPS && d_y.len() >= batch * channels * PLANE);
    let groups = channels.div_ceil(GROUP);
    let mut wide = [[0.0f32; WIDE]; GROUP];
    let mut acc = vec![[[[0.0f32; LANES]; TAPS]; GROUP]; groups];
    let mut bias = vec![[[0.0f32; LANES]; GROUP]; groups];
    let mut tail = vec![[[0.0f32; TAPS]; GROUP]; groups];
    let mut tail_bias = vec![[0.0f32; GROUP]; groups];
    for (x, dy) in obs
        .chunks_exact(IN_LEN)
        .zip(d_y.chunks_exact(channels * PLANE))
        .take(batch)
    {
        for g in 0..groups {
            let real = group_len(g, channels);
            // dY in the WIDE layout; the padding columns (and padding channels) stay 0.
            let dy = &dy[g * GROUP * PLANE..(g * GROUP + real) * PLANE];
            for (plane, dy) in wide.iter_mut().zip(dy.chunks_exact(PLANE)) {
                for (dst, src) in plane
                    .chunks_exact_mut(IN_SIDE)
                    .zip(dy.chunks_exact(CONV_SIDE))
                {
                    dst[..CONV_SIDE].copy_from_slice(src);
                }
            }
            for plane in &mut wide[real..] {
                plane.fill(0.0);
            }
            let (acc, bias) = (&mut acc[g], &mut bias[g]);
            let (tail, tail_bias) = (&mut tail[g], &mut tail_bias[g]);
            for (plane, bias) in wide.iter().zip(bias.iter_mut()) {
                let mut a = *bias;
                for q in (0..CHUNKS).map(|c| c * LANES) {
                    for (a, &g) in a.iter_mut().zip(&plane[q..q + LANES]) {
                        *a += g;
                    }
                }
                *bias = a;
            }
            for tap in 0..TAPS {
                let off = tap_offset(tap);
                let mut a = [[0.0f32; LANES]; GROUP];
                for (a, acc) in a.iter_mut().zip(acc.iter()) {
                    *a = acc[tap];
                }
                for q in (0..CHUNKS).map(|c| c * LANES) {
                    let xs: &[f32; LANES] =
                        x[off + q..off + q + LANES].try_into().expect("16 lanes");
                    for (a, plane) in a.iter_mut().zip(&wide) {
                        for ((a, &g), &xv) in a.iter_mut().zip(&plane[q..q + LANES]).zip(xs) {
                            *a += g * xv;
                        }
                    }
                }
                for (a, acc) in a.iter().zip(acc.iter_mut()) {
                    acc[tap] = *a;
                }
            }
            for q in CHUNKS * LANES..WIDE - 1 {
                for (j, plane) in wide.iter().enumerate() {
                    tail_bias[j] += plane[q];
                    for tap in 0..TAPS {
                        tail[j][tap] += plane[q] * x[tap_offset(tap) + q];
                    }
                }
            }
        }
    }
    for oc in 0..channels {
        let (g, j) = (oc / GROUP, oc % GROUP);
        d_b[oc] += bias[g][j].iter().sum::<f32>() + tail_bias[g][j];
        for tap in 0..TAPS {
            d_w[oc * TAPS + tap] += acc[g][j][tap].iter().sum::<f32>() + tail[g][j][tap];
        }
    }
}

fn relu(v: &mut [f32]) {
    for x in v {
        *x = x.max(0.0);
    }
}

/// Zeroes the gradient where the (post-ReLU) activation is zero.
fn relu_backward(activation: &[f32], grad: &mut [f32]) {
    for (g, &a) in grad.iter_mut().zip(activation) {
        *g = if a > 0.0 { *g } else { 0.0 };
    }
}

/// A row- or column-major view of an `rows x cols` matrix inside a slice: element `(r, c)` at
/// `r * row_stride + c * col_stride`.
#[derive(Clone, Copy)]
struct Layout {
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

impl Layout {
    /// Row-major (`cols` contiguous) when `transposed` is false; the transpose of a row-major
    /// `cols x rows` matrix otherwise.
    fn new(rows: usize, cols: usize, transposed: bool) -> Self {
        let (row_stride, col_stride) = if transposed { (1, rows) } else { (cols, 1) };
        Self {
            rows,
            cols,
            row_stride,
            col_stride,
        }
    }

    /// Whether every element lies inside a slice of `len` floats.
    fn fits(&self, len: usize) -> bool {
        self.rows == 0
            || self.cols == 0
            || (self.rows - 1) * self.row_stride + (self.cols - 1) * self.col_stride < len
    }
}

/// `c = a b`, or `c += a b` when `accumulate`, on the `gemm` crate's kernels (AVX-512 where
/// the CPU has it), single-threaded: the trainer runs one net per core.
fn sgemm(a: (&[f32], Layout), b: (&[f32], Layout), c: (&mut [f32], Layout), accumulate: bool) {
    let ((a, la), (b, lb), (c, lc)) = (a, b, c);
    assert!(la.cols == lb.rows && lc.rows == la.rows && lc.cols == lb.cols);
    assert!(la.fits(a.len()) && lb.fits(b.len()) && lc.fits(c.len()));
    let s = |x: usize| x as isize;
    // SAFETY: the asserts above keep every element the strides address inside its slice, and
    // `c` is borrowed mutably, so it overlaps neither input.
    unsafe {
        gemm::gemm(
            lc.rows,
            lc.cols,
            la.cols,
            c.as_mut_ptr(),
            s(lc.col_stride),
            s(lc.row_stride),
            accumulate,
            a.as_ptr(),
            s(la.col_stride),
            s(la.row_stride),
            b.as_ptr(),
            s(lb.col_stride),
            s(lb.row_stride),
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// `y[b, o] = sum_i x[b, i] w[o, i] + bias[o]`.
fn linear(
    x: &[f32],
    batch: usize,
    n_in: usize,
    w: &[f32],
    bias: &[f32],
    n_out: usize,
    y: &mut [f32],
) {
    for row in y.chunks_exact_mut(n_out) {
        row.copy_from_slice(bias);
    }
    sgemm(
        (x, Layout::new(batch, n_in, false)),
        (w, Layout::new(n_in, n_out, true)),
        (y, Layout::new(batch, n_out, false)),
        true,
    );
}

/// Accumulates `d_w += d_y^T x`, `d_b += sum_b d_y`, and writes `d_x = d_y w` if asked.
#[allow(clippy::too_many_arguments)]
fn linear_backward(
    d_y: &[f32],
    x: &[f32],
    batch: usize,
    n_in: usize,
    n_out: usize,
    w: &[f32],
    d_w: &mut [f32],
    d_b: &mut [f32],
    d_x: Option<&mut Vec<f32>>,
) {
    for row in d_y.chunks_exact(n_out).take(batch) {
        for (b, g) in d_b.iter_mut().zip(row) {
            *b += g;
        }
    }
    sgemm(
        (d_y, Layout::new(n_out, batch, true)),
        (x, Layout::new(batch, n_in, false)),
        (d_w, Layout::new(n_out, n_in, false)),
        true,
    );
    if let Some(d_x) = d_x {
        sgemm(
            (d_y, Layout::new(batch, n_out, false)),
            (w, Layout::new(n_out, n_in, false)),
            (d_x, Layout::new(batch, n_in, false)),
            false,
        );
    }
}

/// Row-wise softmax of `logits` (`rows * cols`) into `probs`.
pub fn softmax(logits: &[f32], cols: usize, probs: &mut [f32]) {
    for (l, p) in logits.chunks_exact(cols).zip(probs.chunks_exact_mut(cols)) {
        let max = l.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let mut sum = 0.0;
        for (pi, &li) in p.iter_mut().zip(l) {
            *pi = (li - max).exp();
            sum += *pi;
        }
        for pi in p.iter_mut() {
            *pi /= sum;
        }
    }
}

/// Zero for magnitudes below 1e-30 (well above the subnormal range), else `x`.
#[inline]
fn flush(x: f32) -> f32 {
    if x.abs() < 1e-30 {
        0.0
    } else {
        x
    }
}

/// Adam (Kingma & Ba), with PyTorch's defaults for everything but the learning rate.
#[derive(Clone, Debug)]
pub struct Adam {
    /// Learning rate.
    pub lr: f32,
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Denominator term.
    pub eps: f32,
    /// Steps taken.
    pub t: u32,
    m: Net,
    v: Net,
}

impl Adam {
    /// An optimiser for nets of `net`'s shape.
    pub fn new(net: &Net, lr: f32) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            t: 0,
            m: net.zeros_like(),
            v: net.zeros_like(),
        }
    }

    /// The moments (for checkpoints).
    pub fn moments(&self) -> (&Net, &Net) {
        (&self.m, &self.v)
    }

    /// Restores moments and step count from a checkpoint.
    pub fn restore(&mut self, m: Net, v: Net, t: u32) {
        self.m = m;
        self.v = v;
        self.t = t;
    }

    /// One update of `net` along `grad`.
    pub fn step(&mut self, net: &mut Net, grad: &Net) {
        self.t += 1;
        let (b1, b2) = (self.beta1, self.beta2);
        let c1 = 1.0 - b1.powi(self.t as i32);
        let c2 = 1.0 - b2.powi(self.t as i32);
        let step = self.lr / c1;
        let c2_sqrt = c2.sqrt();
        for (((p, g), m), v) in net
            .tensors_mut()
            .into_iter()
            .zip(grad.tensors())
            .zip(self.m.tensors_mut())
            .zip(self.v.tensors_mut())
        {
            adam_update(p, g, m, v, [b1, b2, step, c2_sqrt, self.eps]);
        }
    }
}

/// Adam's update of one tensor `p` with gradient `g` and moments `m`, `v`; `k` is `[beta1,
/// beta2, lr / (1 - beta1^t), sqrt(1 - beta2^t), eps]`.
#[multiversion::multiversion(targets = "simd")]
fn adam_update(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], k: [f32; 5]) {
    let [b1, b2, step, c2_sqrt, eps] = k;
    for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        // Moments of parameters whose gradient stays 0 (dead ReLU units) decay towards
        // subnormal floats, which are ~100x slower on x86: flush them to zero.
        *m = flush(b1 * *m + (1.0 - b1) * g);
        *v = flush(b2 * *v + (1.0 - b2) * g * g);
        *p -= step * *m / (v.sqrt() / c2_sqrt + eps);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn sample_obs(batch: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..batch * IN_LEN)
            .map(|_| rng.random_range(0.0..1.0))
            .collect()
    }

    /// Loss = sum of outputs times fixed random coefficients.
    fn loss(net: &Net, obs: &[f32], batch: usize, coef: &[f32]) -> f64 {
        let mut ws = Workspace::default();
        net.forward(obs, batch, &mut ws);
        ws.output()
            .iter()
            .zip(coef)
            .map(|(a, b)| f64::from(a * b))
            .sum()
    }

    /// Widths to test at: the paper's, and one whose conv channels fill no whole group.
    const TEST_WIDTHS: [Widths; 2] = [
        Widths::PAPER,
        Widths {
            conv_channels: 6,
            hidden: 17,
        },
    ];

    #[test]
    fn gradients_match_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for (widths, out) in TEST_WIDTHS.into_iter().flat_map(|w| [(w, ACTIONS), (w, 1)]) {
            let net = Net::init(widths, out, &mut rng);
            let batch = 3;
            let obs = sample_obs(batch, &mut rng);
            let coef: Vec<f32> = (0..batch * out)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let mut ws = Workspace::default();
            net.forward(&obs, batch, &mut ws);
            let mut grad = net.zeros_like();
            net.backward(&obs, &coef, &mut ws, &mut grad);
            // Probe a few parameters of every tensor.
            for ti in 0..8 {
                let len = net.tensors()[ti].len();
                for _ in 0..4 {
                    let i = rng.random_range(0..len);
                    let h = 1e-2f32;
                    let mut plus = net.clone();
                    plus.tensors_mut()[ti][i] += h;
                    let mut minus = net.clone();
                    minus.tensors_mut()[ti][i] -= h;
                    let numeric = (loss(&plus, &obs, batch, &coef)
                        - loss(&minus, &obs, batch, &coef))
                        / (2.0 * f64::from(h));
                    let analytic = f64::from(grad.tensors()[ti][i]);
                    assert!(
                        (numeric - analytic).abs() < 2e-2 * (1.0 + analytic.abs()),
                        "{widths}, out {out}, tensor {ti} [{i}]: numeric {numeric} analytic \
                         {analytic}"
                    );
                }
            }
        }
    }

    /// The convolution and its gradient against their definitions, at every weight and output.
    /// At widths of whole groups, of a partial last group, and of one channel.
    #[test]
    fn convolution_matches_its_definition() {
        for channels in [4, 6, 1, 8] {
            convolution_matches_its_definition_at(channels);
        }
    }

    fn convolution_matches_its_definition_at(channels: usize) {
        let mut rng = ChaCha8Rng::seed_from_u64(9 + channels as u64);
        let flat = channels * PLANE;
        let batch = 5;
        let obs: Vec<f32> = (0..batch * IN_LEN)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let w: Vec<f32> = (0..channels * TAPS)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let b: Vec<f32> = (0..channels).map(|_| rng.random_range(-0.5..0.5)).collect();
        let d_y: Vec<f32> = (0..batch * flat)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let mut y = vec![0.0; batch * flat];
        conv_relu(&w, &b, Inputs::Dense(&obs), batch, &mut y);
        let (mut d_w, mut d_b) = (vec![0.5; w.len()], vec![0.5; b.len()]);
        conv_backward(&obs, &d_y, batch, &mut d_w, &mut d_b);
        let (mut ref_w, mut ref_b) = (vec![0.5f64; w.len()], vec![0.5f64; b.len()]);
        for s in 0..batch {
            let x = |ic: usize, h: usize, c: usize| {
                f64::from(obs[s * IN_LEN + (ic * IN_SIDE + h) * IN_SIDE + c])
            };
            for oc in 0..channels {
                for h in 0..CONV_SIDE {
                    for c in 0..CONV_SIDE {
                        let mut v = f64::from(b[oc]);
                        for ic in 0..IN_CHANNELS {
                            for kh in 0..KERNEL {
                                for kw in 0..KERNEL {
                                    let tap = (ic * KERNEL + kh) * KERNEL + kw;
                                    v += f64::from(w[oc * TAPS + tap]) * x(ic, h + kh, c + kw);
                                    let g = f64::from(
                                        d_y[s * flat + (oc * CONV_SIDE + h) * CONV_SIDE + c],
                                    );
                                    ref_w[oc * TAPS + tap] += g * x(ic, h + kh, c + kw);
                                }
                            }
                        }
                        ref_b[oc] +=
                            f64::from(d_y[s * flat + (oc * CONV_SIDE + h) * CONV_SIDE + c]);
                        let got = f64::from(y[s * flat + (oc * CONV_SIDE + h) * CONV_SIDE + c]);
                        assert!(
                            (got - v.max(0.0)).abs() < 1e-5,
                            "{channels} channels: y[{s},{oc},{h},{c}]: {got} vs {v}"
                        );
                    }
                }
            }
        }
        for (i, (&g, &r)) in d_w.iter().zip(&ref_w).enumerate() {
            assert!((f64::from(g) - r).abs() < 1e-3, "d_w[{i}]: {g} vs {r}");
        }
        for (i, (&g, &r)) in d_b.iter().zip(&ref_b).enumerate() {
            assert!((f64::from(g) - r).abs() < 1e-3, "d_b[{i}]: {g} vs {r}");
        }
    }

    /// A test's compact form: one value per float, `v / 64`.
    fn sixty_fourths(sample: &[u16], out: &mut [f32]) {
        for (o, &v) in out.iter_mut().zip(sample) {
            *o = f32::from(v) / 64.0;
        }
    }

    #[test]
    fn compact_inputs_give_the_outputs_of_their_floats() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let net = Net::init(Widths::new(6, 32).unwrap(), ACTIONS, &mut rng);
        let batch = 5;
        let compact: Vec<u16> = (0..batch * IN_LEN)
            .map(|_| rng.random_range(0..256))
            .collect();
        let dense: Vec<f32> = compact.iter().map(|&v| f32::from(v) / 64.0).collect();
        let mut ws = Workspace::default();
        net.forward(&dense, batch, &mut ws);
        let want = ws.output().to_vec();
        let inputs = Inputs::Compact {
            samples: &compact,
            len: IN_LEN,
            expand: sixty_fourths,
        };
        net.forward_inputs(inputs, batch, &mut ws);
        assert_eq!(ws.output(), &want[..]);
        // A sub-batch is the same samples.
        net.forward_inputs(inputs.range(2, 3), 3, &mut ws);
        assert_eq!(ws.output(), &want[2 * ACTIONS..]);
        assert_ne!(want[..ACTIONS], want[ACTIONS..2 * ACTIONS]);
    }

    #[test]
    #[should_panic(expected = "batch samples")]
    fn a_batch_of_the_wrong_size_is_refused() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let net = Net::init(Widths::PAPER, ACTIONS, &mut rng);
        let compact = vec![0u16; 2 * IN_LEN + 1];
        let inputs = Inputs::Compact {
            samples: &compact,
            len: IN_LEN,
            expand: sixty_fourths,
        };
        net.forward_inputs(inputs, 2, &mut Workspace::default());
    }

    #[test]
    fn linear_layers_match_their_definition() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (batch, n_in, n_out) = (7, 37, 5);
        let mut random =
            |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
        let (x, w, bias, d_y) = (
            random(batch * n_in),
            random(n_out * n_in),
            random(n_out),
            random(batch * n_out),
        );
        let mut y = vec![9.0; batch * n_out];
        linear(&x, batch, n_in, &w, &bias, n_out, &mut y);
        // The gradients accumulate onto what is there; d_x is overwritten.
        let (mut d_w, mut d_b, mut d_x) =
            (vec![0.25; w.len()], vec![0.5; n_out], vec![3.0; x.len()]);
        linear_backward(
            &d_y,
            &x,
            batch,
            n_in,
            n_out,
            &w,
            &mut d_w,
            &mut d_b,
            Some(&mut d_x),
        );
        let close = |a: f32, b: f64, what: &str| {
            assert!((f64::from(a) - b).abs() < 1e-4, "{what}: {a} against {b}");
        };
        for s in 0..batch {
            for o in 0..n_out {
                let v: f64 = (0..n_in)
                    .map(|i| f64::from(x[s * n_in + i]) * f64::from(w[o * n_in + i]))
                    .sum();
                close(y[s * n_out + o], v + f64::from(bias[o]), "y");
            }
            for i in 0..n_in {
                let v: f64 = (0..n_out)
                    .map(|o| f64::from(d_y[s * n_out + o]) * f64::from(w[o * n_in + i]))
                    .sum();
                close(d_x[s * n_in + i], v, "d_x");
            }
        }
        for o in 0..n_out {
            for i in 0..n_in {
                let v: f64 = (0..batch)
                    .map(|s| f64::from(d_y[s * n_out + o]) * f64::from(x[s * n_in + i]))
                    .sum();
                close(d_w[o * n_in + i], 0.25 + v, "d_w");
            }
            let v: f64 = (0..batch).map(|s| f64::from(d_y[s * n_out + o])).sum();
            close(d_b[o], 0.5 + v, "d_b");
        }
    }

    #[test]
    fn the_mean_of_nets_averages_every_weight() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let w = Widths::PAPER;
        let (a, b, c) = (
            Net::init(w, ACTIONS, &mut rng),
            Net::init(w, ACTIONS, &mut rng),
            Net::init(w, ACTIONS, &mut rng),
        );
        let m = Net::mean(&[&a, &b, &c]).unwrap();
        for (((tm, ta), tb), tc) in m
            .tensors()
            .into_iter()
            .zip(a.tensors())
            .zip(b.tensors())
            .zip(c.tensors())
        {
            for (((&x, &p), &q), &r) in tm.iter().zip(ta).zip(tb).zip(tc) {
                assert!((x - (p + q + r) / 3.0).abs() < 1e-6);
            }
        }
        assert_eq!(Net::mean(&[&a]).unwrap(), a);
        assert!(Net::mean(&[]).is_none());
        let near_b = Net::weighted_sum(&[(&a, 0.25), (&b, 0.75)]).unwrap();
        for ((tm, ta), tb) in near_b
            .tensors()
            .into_iter()
            .zip(a.tensors())
            .zip(b.tensors())
        {
            for ((&x, &p), &q) in tm.iter().zip(ta).zip(tb) {
                assert!((x - (0.25 * p + 0.75 * q)).abs() < 1e-6);
            }
        }
        assert!(Net::weighted_sum(&[(&a, 1.0), (&Net::zeros(w, 1), 0.0)]).is_none());
        assert!(
            Net::mean(&[&a, &Net::zeros(w, 1)]).is_none(),
            "output sizes differ"
        );
        let wider = Widths { hidden: 201, ..w };
        assert!(
            Net::mean(&[&a, &Net::zeros(wider, ACTIONS)]).is_none(),
            "widths differ"
        );
    }

    #[test]
    fn softmax_rows_sum_to_one() {
        let mut p = [0.0; 6];
        softmax(&[1.0, 2.0, 3.0, 0.0, 0.0, 1000.0], 3, &mut p);
        assert!((p[..3].iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert!(p[2] > p[1] && p[1] > p[0]);
        assert!((p[5] - 1.0).abs() < 1e-6, "stable for large logits");
    }

    #[test]
    fn adam_descends_a_quadratic() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut net = Net::init(Widths::PAPER, 1, &mut rng);
        let mut adam = Adam::new(&net, 1e-2);
        let norm = |n: &Net| n.fc3_b[0].abs();
        let start = norm(&net) + 1.0;
        net.fc3_b[0] = start;
        for _ in 0..300 {
            let mut g = net.zeros_like();
            g.fc3_b[0] = 2.0 * net.fc3_b[0];
            adam.step(&mut net, &g);
        }
        assert!(net.fc3_b[0].abs() < 0.1 * start, "{}", net.fc3_b[0]);
    }

    #[test]
    fn widths_out_of_range_name_their_field() {
        assert_eq!(Widths::new(4, 200), Ok(Widths::PAPER));
        let e = Widths::new(0, 200).unwrap_err();
        assert!(e.contains("conv_channels") && e.contains("1..=64"), "{e}");
        let e = Widths::new(4, 5000).unwrap_err();
        assert!(e.contains("hidden") && e.contains("1..=2048"), "{e}");
    }
}
