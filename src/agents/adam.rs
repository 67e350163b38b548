//! Adam with decoupled weight decay (Kingma & Ba 2015; Loshchilov & Hutter 2019) over one flat
//! parameter vector, with its moments and step count readable and restorable so a resumed run
//! continues with the optimiser it stopped with (docs/design.md §S). The arithmetic is
//! candle-nn's `AdamW::step`, operation for operation, so its results are the same bits.

use crate::snapshot::{Reader, SnapshotError, Writer};
use candle_core::{Tensor, Var};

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

/// The optimiser of one flat parameter vector.
pub struct Adam {
    pub params: AdamParams,
    m: Var,
    v: Var,
    step_t: u64,
}

impl Adam {
    /// Zero moments shaped like `param`.
    pub fn new(param: &Var, params: AdamParams) -> candle_core::Result<Self> {
        Ok(Self {
            params,
            m: Var::zeros(param.shape(), param.dtype(), param.device())?,
            v: Var::zeros(param.shape(), param.dtype(), param.device())?,
            step_t: 0,
        })
    }

    pub fn set_learning_rate(&mut self, lr: f64) {
        self.params.lr = lr;
    }

    /// One step of `theta` along the gradient `g`.
    pub fn step(&mut self, theta: &Var, g: &Tensor) -> candle_core::Result<()> {
        self.step_t += 1;
        let p = self.params;
        let lr_lambda = p.lr * p.weight_decay;
        let scale_m = 1f64 / (1f64 - p.beta1.powi(self.step_t as i32));
        let scale_v = 1f64 / (1f64 - p.beta2.powi(self.step_t as i32));
        let next_m = ((self.m.as_tensor() * p.beta1)? + (g * (1.0 - p.beta1))?)?;
        let next_v = ((self.v.as_tensor() * p.beta2)? + (g.sqr()? * (1.0 - p.beta2))?)?;
        let m_hat = (&next_m * scale_m)?;
        let v_hat = (&next_v * scale_v)?;
        let next_theta = (theta.as_tensor() * (1f64 - lr_lambda))?;
        let adjusted_grad = (m_hat / (v_hat.sqrt()? + p.eps)?)?;
        let next_theta = (next_theta - (adjusted_grad * p.lr)?)?;
        self.m.set(&next_m)?;
        self.v.set(&next_v)?;
        theta.set(&next_theta)
    }

    /// Moments and step count (the learning rate follows the run's schedule, not the file), of
    /// row `slot` when the parameters are S stacked networks (0 otherwise).
    pub fn save(&self, w: &mut Writer, slot: usize) -> candle_core::Result<()> {
        w.put(&self.step_t);
        w.put(&crate::agents::nets::slot_row(self.m.as_tensor(), slot)?);
        w.put(&crate::agents::nets::slot_row(self.v.as_tensor(), slot)?);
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
        let m_all = self.m.as_tensor();
        let n = m_all.elem_count() / crate::agents::nets::stack_len(m_all);
        let mut m = vec![0f32; n];
        let mut v = vec![0f32; n];
        r.fill(&mut m, "Adam's first moment")?;
        r.fill(&mut v, "Adam's second moment")?;
        let set = |var: &Var, x: &[f32]| -> candle_core::Result<()> {
            var.set(&crate::agents::nets::with_slot_row(
                var.as_tensor(),
                slot,
                x,
            )?)
        };
        set(&self.m, &m)
            .and_then(|_| set(&self.v, &v))
            .map_err(|e| r.invalid(format!("Adam's moments: {e}")))?;
        self.step_t = t;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;
    use candle_nn::{AdamW, Optimizer, ParamsAdamW};

    #[test]
    fn steps_are_candle_adamw_bit_for_bit_and_survive_a_save_and_load() {
        let dev = Device::Cpu;
        let init: Vec<f32> = (0..37).map(|i| ((i * 7 % 11) as f32 - 5.0) * 0.1).collect();
        let ours_p = Var::from_slice(&init, 37, &dev).unwrap();
        let theirs_p = Var::from_slice(&init, 37, &dev).unwrap();
        let params = AdamParams::new(3e-3, 1e-8, 0.01);
        let mut ours = Adam::new(&ours_p, params).unwrap();
        let mut theirs = AdamW::new(
            vec![theirs_p.clone()],
            ParamsAdamW {
                lr: params.lr,
                beta1: params.beta1,
                beta2: params.beta2,
                eps: params.eps,
                weight_decay: params.weight_decay,
            },
        )
        .unwrap();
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
        let bits = |v: &Var| -> Vec<u32> {
            v.as_tensor()
                .to_vec1::<f32>()
                .unwrap()
                .iter()
                .map(|x| x.to_bits())
                .collect()
        };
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
