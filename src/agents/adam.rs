//! Adam with decoupled weight decay (Kingma & Ba 2015; Loshchilov & Hutter 2019) over one flat
//! parameter vector, with its moments and step count readable and restorable so a resumed run
//! continues with the optimiser it stopped with (docs/design.md §S). The arithmetic is
//! candle-nn's `AdamW::step`, operation for operation, so its results are the same bits.
//!
//! Why one pass: written as candle ops, a step is fifteen element-wise passes over the
//! parameters, each into a freshly allocated tensor, and then three copies back into the
//! variables. Here every element goes through the same f32 operations in the same order
//! (candle's `x * c` is `x · c + 0`, `x + c` is `x · 1 + c`; element-wise IEEE arithmetic does
//! not depend on how it is vectorised), updating θ in place and the moments beside it.

use crate::snapshot::{Reader, SnapshotError, Writer};
use candle_core::{CpuStorage, Layout, Tensor, Var};
use std::sync::Mutex;

/// Adam's hyper-parameters (β₁ 0.9, β₂ 0.999 are PyTorch's and SB3's defaults).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamParams {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    /// Decoupled weight decay λ (0 = plain Adam).
    pub weight_decay: f64,
}

impl AdamParams {
    pub fn new(lr: f64, eps: f64, weight_decay: f64) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps,
            weight_decay,
        }
    }
}

/// The optimiser of one flat parameter vector (or of S stacked ones, row by row: no element
/// reads another).
pub struct Adam {
    pub params: AdamParams,
    /// First and second moments, laid out as the parameters: `[P]`, or `[S, P]` row-major.
    m: Vec<f32>,
    v: Vec<f32>,
    /// The networks stacked in the parameters (the rows of `m` and `v`).
    slots: usize,
    step_t: u64,
}

impl Adam {
    /// Zero moments shaped like `param`.
    pub fn new(param: &Var, params: AdamParams) -> candle_core::Result<Self> {
        let n = param.elem_count();
        Ok(Self {
            params,
            m: vec![0.0; n],
            v: vec![0.0; n],
            slots: crate::agents::nets::stack_len(param.as_tensor()),
            step_t: 0,
        })
    }

    pub fn set_learning_rate(&mut self, lr: f64) {
        self.params.lr = lr;
    }

    /// One step of `theta` along the gradient `g` (of `theta`'s shape).
    pub fn step(&mut self, theta: &Var, g: &Tensor) -> candle_core::Result<()> {
        if theta.elem_count() != self.m.len() || g.elem_count() != self.m.len() {
            return Err(candle_core::Error::Msg(format!(
                "Adam of {} parameters stepping {} along a gradient of {}",
                self.m.len(),
                theta.elem_count(),
                g.elem_count()
            )));
        }
        self.step_t += 1;
        let c = StepConstants::new(self.params, self.step_t);
        let op = AdamStep {
            c,
            moments: Mutex::new((&mut self.m, &mut self.v)),
        };
        theta.as_tensor().inplace_op2(&g.contiguous()?, &op)
    }

    /// Row `slot` of a moment (the whole vector for a network alone).
    fn row<'a>(&self, moment: &'a [f32], slot: usize) -> &'a [f32] {
        let n = moment.len() / self.slots;
        &moment[slot * n..][..n]
    }

    /// Moments and step count (the learning rate follows the run's schedule, not the file), of
    /// row `slot` when the parameters are S stacked networks (0 otherwise).
    pub fn save(&self, w: &mut Writer, slot: usize) -> candle_core::Result<()> {
        if slot >= self.slots {
            return Err(candle_core::Error::Msg(format!(
                "slot {slot} of {} stacked networks",
                self.slots
            )));
        }
        w.put(&self.step_t);
        w.put(&self.row(&self.m, slot).to_vec());
        w.put(&self.row(&self.v, slot).to_vec());
        Ok(())
    }

    /// Restore what [`Adam::save`] wrote into slot `slot` (0 for a network alone). The step
    /// count is one for every slot of a stack: slot 0 sets it, and a later slot must bring the
    /// same one (the runs of a batch step together).
    pub fn load(&mut self, r: &mut Reader<'_>, slot: usize) -> Result<(), SnapshotError> {
        let t: u64 = r.get()?;
        if slot > 0 && t != self.step_t {
            return Err(r.invalid(format!(
                "Adam's step count {t} is not the {} of the batch's other runs",
                self.step_t
            )));
        }
        if slot >= self.slots {
            return Err(r.invalid(format!(
                "Adam's moments for slot {slot} of {} stacked networks",
                self.slots
            )));
        }
        let n = self.m.len() / self.slots;
        let mut m = vec![0f32; n];
        let mut v = vec![0f32; n];
        r.fill(&mut m, "Adam's first moment")?;
        r.fill(&mut v, "Adam's second moment")?;
        self.m[slot * n..][..n].copy_from_slice(&m);
        self.v[slot * n..][..n].copy_from_slice(&v);
        self.step_t = t;
        Ok(())
    }
}

/// A step's constants as candle's f32 kernels see them (`T::from_f64` of the f64 values
/// `AdamW::step` computes).
#[derive(Clone, Copy)]
struct StepConstants {
    beta1: f32,
    one_minus_beta1: f32,
    beta2: f32,
    one_minus_beta2: f32,
    scale_m: f32,
    scale_v: f32,
    /// 1 − lr·λ: what the decoupled weight decay keeps of θ.
    keep: f32,
    eps: f32,
    lr: f32,
}

impl StepConstants {
    fn new(p: AdamParams, step_t: u64) -> Self {
        let lr_lambda = p.lr * p.weight_decay;
        Self {
            beta1: p.beta1 as f32,
            one_minus_beta1: (1.0 - p.beta1) as f32,
            beta2: p.beta2 as f32,
            one_minus_beta2: (1.0 - p.beta2) as f32,
            scale_m: (1f64 / (1f64 - p.beta1.powi(step_t as i32))) as f32,
            scale_v: (1f64 / (1f64 - p.beta2.powi(step_t as i32))) as f32,
            keep: (1f64 - lr_lambda) as f32,
            eps: p.eps as f32,
            lr: p.lr as f32,
        }
    }

    /// One element: θ, m, v ← the step along g, as `AdamW::step`'s ops compute it.
    #[inline(always)]
    fn apply(&self, theta: &mut f32, m: &mut f32, v: &mut f32, g: f32) {
        // next_m = m·β₁ + g·(1 − β₁); next_v = v·β₂ + g²·(1 − β₂)
        let next_m = (*m * self.beta1 + 0.0) + (g * self.one_minus_beta1 + 0.0);
        let next_v = (*v * self.beta2 + 0.0) + ((g * g) * self.one_minus_beta2 + 0.0);
        // the bias-corrected moments
        let m_hat = next_m * self.scale_m + 0.0;
        let v_hat = next_v * self.scale_v + 0.0;
        // θ·(1 − lr·λ) − lr · m̂ / (√v̂ + ε)
        let decayed = *theta * self.keep + 0.0;
        let adjusted = m_hat / (v_hat.sqrt() + self.eps);
        *theta = decayed - (adjusted * self.lr + 0.0);
        *m = next_m;
        *v = next_v;
    }

    /// [`Self::apply`] over every element, in the widest vectors this CPU has. Each element's
    /// operations are IEEE-exact (no FMA is written and rustc never contracts `a * b + c`), so
    /// the 16-lane build gives the same bits as the scalar one; only more elements per
    /// instruction.
    fn apply_all(&self, theta: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32]) {
        #[cfg(target_arch = "x86_64")]
        if crate::parallel::has_avx512f() {
            // SAFETY: the CPU supports AVX-512F (checked just above).
            unsafe { self.apply_all_avx512(theta, m, v, g) };
            return;
        }
        self.apply_all_impl(theta, m, v, g);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    fn apply_all_avx512(&self, theta: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32]) {
        self.apply_all_impl(theta, m, v, g);
    }

    #[inline(always)]
    fn apply_all_impl(&self, theta: &mut [f32], m: &mut [f32], v: &mut [f32], g: &[f32]) {
        for (((t, m), v), &g) in theta.iter_mut().zip(m.iter_mut()).zip(v.iter_mut()).zip(g) {
            self.apply(t, m, v, g);
        }
    }
}

/// The in-place step on (θ, g), holding the moments it updates beside θ.
struct AdamStep<'a> {
    c: StepConstants,
    moments: Mutex<(&'a mut Vec<f32>, &'a mut Vec<f32>)>,
}

impl candle_core::InplaceOp2 for AdamStep<'_> {
    fn name(&self) -> &'static str {
        "adam-step"
    }

    fn cpu_fwd(
        &self,
        theta: &mut CpuStorage,
        lt: &Layout,
        g: &CpuStorage,
        lg: &Layout,
    ) -> candle_core::Result<()> {
        let (theta, g) = crate::agents::nets::in_place_operands(theta, lt, g, lg, "Adam")?;
        let mut guard = self
            .moments
            .lock()
            .map_err(|_| candle_core::Error::Msg("Adam: moments poisoned".into()))?;
        let (m, v) = &mut *guard;
        self.c.apply_all(theta, m, v, g);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;
    use candle_nn::{AdamW, Optimizer, ParamsAdamW};

    /// candle-nn's AdamW with the same hyper-parameters, on `p`.
    fn candle_adamw(p: &Var, params: AdamParams) -> AdamW {
        AdamW::new(
            vec![p.clone()],
            ParamsAdamW {
                lr: params.lr,
                beta1: params.beta1,
                beta2: params.beta2,
                eps: params.eps,
                weight_decay: params.weight_decay,
            },
        )
        .unwrap()
    }

    fn bits(v: &Var) -> Vec<u32> {
        let x = v
            .as_tensor()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        x.iter().map(|x| x.to_bits()).collect()
    }

    /// A stack of networks steps as candle's AdamW steps the same `[S, P]` tensor, and each
    /// row's saved moments are what that row alone would carry.
    #[test]
    fn a_stack_steps_as_candle_adamw_does_row_by_row() {
        let dev = Device::Cpu;
        let (s, p) = (3, 13);
        let init: Vec<f32> = (0..s * p)
            .map(|i| ((i * 5 % 17) as f32 - 8.0) * 0.07)
            .collect();
        let ours_p = Var::from_slice(&init, (s, p), &dev).unwrap();
        let theirs_p = Var::from_slice(&init, (s, p), &dev).unwrap();
        let params = AdamParams::new(1e-3, 1e-4, 0.0);
        let mut ours = Adam::new(&ours_p, params).unwrap();
        let mut theirs = candle_adamw(&theirs_p, params);
        for k in 0..6 {
            let g: Vec<f32> = (0..s * p)
                .map(|i| ((i * 3 + k) as f32).cos() * 2.0)
                .collect();
            let g = Tensor::from_slice(&g, (s, p), &dev).unwrap();
            ours.step(&ours_p, &g).unwrap();
            let loss = (theirs_p.as_tensor() * &g).unwrap().sum_all().unwrap();
            theirs.step(&loss.backward().unwrap()).unwrap();
        }
        assert_eq!(bits(&ours_p), bits(&theirs_p));
        let mut w = Writer::default();
        ours.save(&mut w, 2).unwrap();
        let mut alone = Adam::new(
            &Var::zeros(p, candle_core::DType::F32, &dev).unwrap(),
            params,
        )
        .unwrap();
        alone.load(&mut Reader::new(&w.buf), 0).unwrap();
        assert_eq!(alone.m, ours.m[2 * p..]);
        assert_eq!(alone.v, ours.v[2 * p..]);
        assert!(ours.save(&mut Writer::default(), 3).is_err());
    }

    #[test]
    fn steps_are_candle_adamw_bit_for_bit_and_survive_a_save_and_load() {
        let dev = Device::Cpu;
        let init: Vec<f32> = (0..37).map(|i| ((i * 7 % 11) as f32 - 5.0) * 0.1).collect();
        let ours_p = Var::from_slice(&init, 37, &dev).unwrap();
        let theirs_p = Var::from_slice(&init, 37, &dev).unwrap();
        let params = AdamParams::new(3e-3, 1e-8, 0.01);
        let mut ours = Adam::new(&ours_p, params).unwrap();
        let mut theirs = candle_adamw(&theirs_p, params);
        let grad = |k: usize| -> Tensor {
            let g: Vec<f32> = (0..37).map(|i| ((i + k) as f32).sin()).collect();
            Tensor::from_slice(&g, 37, &dev).unwrap()
        };
        for k in 0..5 {
            let g = grad(k);
            ours.step(&ours_p, &g).unwrap();
            let loss = (theirs_p.as_tensor() * &g).unwrap().sum_all().unwrap();
            theirs.step(&loss.backward().unwrap()).unwrap();
        }
        assert_eq!(bits(&ours_p), bits(&theirs_p));

        // A restored optimiser continues exactly as the original does.
        let mut w = Writer::default();
        ours.save(&mut w, 0).unwrap();
        let copy_p =
            Var::from_slice(&ours_p.as_tensor().to_vec1::<f32>().unwrap(), 37, &dev).unwrap();
        let mut copy = Adam::new(&copy_p, params).unwrap();
        copy.load(&mut Reader::new(&w.buf), 0).unwrap();
        for k in 5..8 {
            ours.step(&ours_p, &grad(k)).unwrap();
            copy.step(&copy_p, &grad(k)).unwrap();
        }
        assert_eq!(bits(&ours_p), bits(&copy_p));
        assert_ne!(copy.step_t, 0);
    }
}
