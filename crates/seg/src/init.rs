//! Seeded initialisation of trainable variables: a [`candle_nn::VarMap`] whose new variables
//! draw their values from a seeded generator instead of candle's thread-local one, so that a
//! training run with a given `--seed` starts from the same weights every time.
//!
//! candle's `Init::var` draws from an unseeded generator (its CPU device cannot be seeded);
//! [`SeededVars`] implements the same distributions (constants, uniform, normal, Kaiming with
//! candle's fan and gain rules) from a [`StdRng`]. Variables are drawn in the order the model
//! asks for them, which its constructor fixes.

use std::sync::Mutex;

use candle_core::{DType, Device, Shape, Tensor, Var};
use candle_nn::init::{Init, NormalOrUniform};
use candle_nn::var_builder::SimpleBackend;
use candle_nn::{VarBuilder, VarMap};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

/// A [`VarMap`] filled by a seeded generator; [`SeededVars::builder`] gives the
/// [`VarBuilder`] a model is constructed with.
pub struct SeededVars {
    vars: VarMap,
    rng: Mutex<StdRng>,
}

impl SeededVars {
    /// New, empty variables drawn from `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            vars: VarMap::new(),
            rng: Mutex::new(StdRng::seed_from_u64(seed)),
        }
    }

    /// A builder that creates missing variables in `self`'s map (f32, CPU).
    pub fn builder(self) -> (VarMap, VarBuilder<'static>) {
        let vars = self.vars.clone();
        let vb = VarBuilder::from_backend(Box::new(self), DType::F32, Device::Cpu);
        (vars, vb)
    }

    fn draw(&self, shape: &Shape, init: Init) -> Vec<f32> {
        let n = shape.elem_count();
        let mut rng = self.rng.lock().unwrap_or_else(|e| e.into_inner());
        let uniform = |rng: &mut StdRng, lo: f64, up: f64| -> Vec<f32> {
            (0..n).map(|_| rng.random_range(lo..up) as f32).collect()
        };
        let normal = |rng: &mut StdRng, mean: f64, std: f64| -> Vec<f32> {
            match Normal::new(mean, std) {
                Ok(d) => (0..n).map(|_| d.sample(rng) as f32).collect(),
                Err(_) => vec![mean as f32; n],
            }
        };
        match init {
            Init::Const(v) => vec![v as f32; n],
            Init::Uniform { lo, up } if up > lo => uniform(&mut rng, lo, up),
            Init::Uniform { lo, .. } => vec![lo as f32; n],
            Init::Randn { mean, stdev } => normal(&mut rng, mean, stdev),
            Init::Kaiming {
                dist,
                fan,
                non_linearity,
            } => {
                let std = non_linearity.gain() / (fan.for_shape(shape).max(1) as f64).sqrt();
                match dist {
                    NormalOrUniform::Uniform => {
                        let bound = 3f64.sqrt() * std;
                        uniform(&mut rng, -bound, bound)
                    }
                    NormalOrUniform::Normal => normal(&mut rng, 0.0, std),
                }
            }
        }
    }
}

impl SimpleBackend for SeededVars {
    fn get(
        &self,
        shape: Shape,
        name: &str,
        init: Init,
        dtype: DType,
        dev: &Device,
    ) -> candle_core::Result<Tensor> {
        let mut data = self.vars.data().lock().unwrap_or_else(|e| e.into_inner());
        if let Some(var) = data.get(name) {
            if var.shape() != &shape {
                candle_core::bail!("shape mismatch on {name}: {shape:?} <> {:?}", var.shape());
            }
            return Ok(var.as_tensor().clone());
        }
        let values = self.draw(&shape, init);
        let var = Var::from_tensor(&Tensor::from_vec(values, shape, dev)?.to_dtype(dtype)?)?;
        let tensor = var.as_tensor().clone();
        data.insert(name.to_string(), var);
        Ok(tensor)
    }

    fn get_unchecked(
        &self,
        name: &str,
        _dtype: DType,
        _dev: &Device,
    ) -> candle_core::Result<Tensor> {
        candle_core::bail!("{name}: seeded variables are created with a shape, not looked up")
    }

    fn contains_tensor(&self, name: &str) -> bool {
        self.vars
            .data()
            .lock()
            .map(|d| d.contains_key(name))
            .unwrap_or(false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weights(seed: u64) -> Vec<Vec<f32>> {
        let (_, vb) = SeededVars::new(seed).builder();
        let a = vb
            .get_with_hints((4, 3, 3, 3), "a", candle_nn::init::DEFAULT_KAIMING_NORMAL)
            .unwrap();
        let b = vb
            .get_with_hints((5, 2), "b", candle_nn::init::DEFAULT_KAIMING_UNIFORM)
            .unwrap();
        let c = vb.get_with_hints(3, "c", Init::Const(0.5)).unwrap();
        [a, b, c]
            .iter()
            .map(|t| t.flatten_all().unwrap().to_vec1::<f32>().unwrap())
            .collect()
    }

    #[test]
    fn the_same_seed_gives_the_same_weights_and_another_seed_others() {
        assert_eq!(weights(7), weights(7));
        assert_ne!(weights(7)[0], weights(8)[0]);
        assert_eq!(weights(3)[2], vec![0.5; 3]);
    }

    #[test]
    fn kaiming_spread_follows_the_fan_in() {
        let (_, vb) = SeededVars::new(1).builder();
        let t = vb
            .get_with_hints((64, 32, 3, 3), "w", candle_nn::init::DEFAULT_KAIMING_NORMAL)
            .unwrap();
        let v = t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let n = v.len() as f64;
        let mean = v.iter().map(|&x| x as f64).sum::<f64>() / n;
        let var = v.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / n;
        // DEFAULT_KAIMING_NORMAL: ReLU gain, fan in 32·3·3 → std √2/√288.
        let want = 2f64.sqrt() / 288f64.sqrt();
        assert!(mean.abs() < 0.01, "{mean}");
        assert!(
            (var.sqrt() / want - 1.0).abs() < 0.05,
            "{} vs {want}",
            var.sqrt()
        );
    }

    #[test]
    fn an_existing_variable_is_returned_and_a_wrong_shape_refused() {
        let (vars, vb) = SeededVars::new(2).builder();
        let a = vb.get_with_hints((2, 2), "a", Init::Const(1.0)).unwrap();
        let again = vb.get_with_hints((2, 2), "a", Init::Const(9.0)).unwrap();
        assert_eq!(
            a.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            again.flatten_all().unwrap().to_vec1::<f32>().unwrap()
        );
        assert!(vb.get_with_hints((3, 2), "a", Init::Const(1.0)).is_err());
        assert_eq!(vars.all_vars().len(), 1);
    }
}
