//! `vec_train._vec_train`: the crate's batched environments for Python: the CPU envs
//! (`envs::VecEnv`) or the WGSL ones stepped by the host (`backend::wgpu::host_env`,
//! docs/design.md §P).
//! `vec_train/vector.py` wraps [`RawVecEnv`] in a Gymnasium `VectorEnv`; this layer checks what
//! the Rust side needs (dtypes, lengths, ranges, NaN) so that nothing a caller passes can
//! panic, releases the GIL while the batch steps, and hands each result back as one numpy copy.

use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;
use vec_train::backend::wgpu::device::GpuContext;
use vec_train::backend::wgpu::host_env::{self, WgpuVecEnv};
use vec_train::envs::acrobot::{AcrobotVec, RewardKind};
use vec_train::envs::lunar_lander::physics::Model;
use vec_train::envs::lunar_lander::LunarLanderVec;
use vec_train::envs::lunar_lander::LunarOptions;
use vec_train::envs::registry::{make_cpu_acrobot, make_cpu_lander};
use vec_train::envs::{ActionSpace, Actions, EnvId, EnvOptions, Precision, StepBatch, VecEnv};
use vec_train::render::{frame_rgb, Act, FrameScene};

/// The batch behind the Python env, as its concrete type: Acrobot's internal state can be read
/// and written (the parity tests against Gymnasium's Acrobot set the same state on both), and
/// `render` draws either from its state.
enum Envs {
    Acrobot(Box<AcrobotVec>),
    Lander(Box<LunarLanderVec>),
    /// Either env on the WGSL backend (`backend="wgpu"`).
    Device(Box<WgpuVecEnv>),
}

/// The envs and the actions of their last step (a lander's frame draws the engines they fired).
struct Batch {
    envs: Envs,
    last: Option<LastActions>,
}

enum LastActions {
    Discrete(Vec<u32>),
    Continuous(Vec<f32>),
}

impl LastActions {
    fn as_actions(&self) -> Actions<'_> {
        match self {
            LastActions::Discrete(a) => Actions::Discrete(a),
            LastActions::Continuous(a) => Actions::Continuous(a),
        }
    }
}

impl Batch {
    /// The Acrobot batch, for the state accessors; `what` names the caller in the error.
    fn acrobot(&mut self, id: EnvId, what: &str) -> PyResult<&mut AcrobotVec> {
        match &mut self.envs {
            Envs::Acrobot(a) => Ok(a),
            Envs::Lander(_) => Err(value_error(format!("{what}: the env is {id}"))),
            Envs::Device(_) => Err(value_error(format!(
                "{what}: backend='wgpu' instances take their state from the device only; use \
                 backend='cpu'"
            ))),
        }
    }

    /// Step either kind of batch once.
    fn step(&mut self, actions: Actions<'_>) -> Result<&StepBatch, String> {
        match &mut self.envs {
            Envs::Acrobot(a) => a.step(actions).map_err(|e| e.to_string()),
            Envs::Lander(e) => e.step(actions).map_err(|e| e.to_string()),
            Envs::Device(d) => d.step(actions).map_err(|e| format!("{e:#}")),
        }
    }

    /// Reset every instance; the first observations.
    fn reset(&mut self) -> Result<Vec<f32>, String> {
        match &mut self.envs {
            Envs::Acrobot(a) => Ok(a.reset().to_vec()),
            Envs::Lander(e) => Ok(e.reset().to_vec()),
            Envs::Device(d) => d.reset().map(|o| o.to_vec()).map_err(|e| format!("{e:#}")),
        }
    }
}

/// Which engine steps the batch: `backend` as `make_vec` takes it, resolved.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Engine {
    Cpu,
    Wgpu,
}

/// N instances of one environment on the CPU backend, stepped together with same-step
/// auto-reset, as `envs::VecEnv` steps them.
#[pyclass(module = "vec_train._vec_train")]
struct RawVecEnv {
    batch: Mutex<Batch>,
    id: EnvId,
    num_envs: usize,
    options: EnvOptions,
    engine: Engine,
    /// The device (`backend="wgpu"`) or why `auto` took the CPU.
    note: String,
    /// Time spent inside the batch's `step` (GIL released) and the steps taken: what the Python
    /// layer costs on top is the caller's wall time minus this (python/bench.py).
    step_ns: AtomicU64,
    steps: AtomicU64,
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The process's one device context (`GpuContext::shared`): every `backend="wgpu"` batch of the
/// process shares it and the programs compiled on it, so a second env or a `reset(seed=...)`
/// does not compile the shaders again.
fn device() -> Result<GpuContext, String> {
    GpuContext::shared().map_err(|e| e.to_string())
}

/// `backend` resolved: `"wgpu"` needs an adapter (or it is an error naming why), `"auto"` takes
/// a hardware one only, as `--backend auto` does (a software rasterizer is slower than the CPU
/// envs). Returns the engine and its note (the adapter, or why not).
fn resolve(backend: &str, id: EnvId, options: &EnvOptions) -> PyResult<(Engine, String)> {
    match backend {
        "cpu" => Ok((Engine::Cpu, "cpu".into())),
        "wgpu" => {
            if let Some(why) = host_env::unsupported(id, options) {
                return Err(value_error(format!(
                    "backend='wgpu': {why}; use backend='cpu'"
                )));
            }
            let ctx = device()
                .map_err(|e| value_error(format!("backend='wgpu': {e}; use backend='cpu'")))?;
            Ok((Engine::Wgpu, ctx.describe()))
        }
        "auto" => {
            let why = match host_env::unsupported(id, options) {
                Some(why) => why,
                None => match device() {
                    Ok(ctx) if ctx.is_software() => format!(
                        "the only adapter, {}, is a software rasterizer, slower than the CPU envs",
                        ctx.describe()
                    ),
                    Ok(ctx) => return Ok((Engine::Wgpu, ctx.describe())),
                    Err(e) => e.to_string(),
                },
            };
            Ok((Engine::Cpu, format!("cpu (auto: {why})")))
        }
        other => Err(value_error(format!(
            "backend must be 'cpu', 'wgpu' or 'auto', got {other:?}"
        ))),
    }
}

fn build(
    engine: Engine,
    id: EnvId,
    num_envs: usize,
    seed: u64,
    options: &EnvOptions,
) -> PyResult<Batch> {
    // A batch that cannot fit is a MemoryError, not an allocation that aborts the interpreter.
    let need = id.instances_bytes(num_envs as u64);
    vec_train::memory::ensure_fits(need, || {
        (
            format!("num_envs={num_envs} ({id} instances)"),
            "lower num_envs".into(),
        )
    })
    .map_err(|e| pyo3::exceptions::PyMemoryError::new_err(e.to_string()))?;
    if engine == Engine::Wgpu {
        let ctx = device().map_err(value_error)?;
        let dev = WgpuVecEnv::new(ctx, id, num_envs, seed, options)
            .map_err(|e| value_error(format!("backend='wgpu': {e:#}")))?;
        return Ok(Batch {
            envs: Envs::Device(Box::new(dev)),
            last: None,
        });
    }
    let envs = if id == EnvId::Acrobot {
        Envs::Acrobot(Box::new(
            make_cpu_acrobot(num_envs, seed, options).map_err(value_error)?,
        ))
    } else {
        Envs::Lander(Box::new(
            make_cpu_lander(id, num_envs, seed, options).map_err(value_error)?,
        ))
    };
    Ok(Batch { envs, last: None })
}

impl RawVecEnv {
    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, Batch>> {
        self.batch.lock().map_err(|_| {
            PyRuntimeError::new_err("the environment batch is poisoned by an earlier failure")
        })
    }

    fn obs_dim(&self) -> usize {
        self.id.obs_dim()
    }

    /// One step of the batch with `actions` (checked by the caller), the GIL released while it
    /// steps; the actions are kept for `render` (a lander's flames).
    fn step_with<'py>(&self, py: Python<'py>, actions: LastActions) -> PyResult<StepArrays<'py>> {
        let mut batch = self.lock()?;
        let arrays = {
            let t0 = Instant::now();
            let b: &mut Batch = &mut batch;
            let out = py
                .detach(|| b.step(actions.as_actions()))
                .map_err(value_error)?;
            self.count(t0);
            step_arrays(py, out, self.num_envs, self.obs_dim())?
        };
        batch.last = Some(actions);
        Ok(arrays)
    }

    fn count(&self, t0: Instant) {
        let ns = t0.elapsed().as_nanos() as u64;
        self.step_ns.fetch_add(ns, Ordering::Relaxed);
        self.steps.fetch_add(1, Ordering::Relaxed);
    }
}

/// The arrays of one step: `obs`, `reward`, `terminated`, `truncated` for every instance, and,
/// where any episode ended, for those instances only ([`Ended`]). Each is one copy of the batch's
/// structure-of-arrays buffers.
type StepArrays<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Option<Ended<'py>>,
);

/// The instances whose episode ended at a step (`done`, ascending): the episode's last
/// observation, its return and length. None on the many steps where no episode ends, which then
/// allocate nothing for them.
type Ended<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<u32>>,
);

/// A drawn frame: RGB bytes and its `(width, height)`.
type Frame = (Vec<u8>, (u32, u32));

/// A new numpy array of `n` elements (or `[n, d]`), each written by `fill`: one allocation owned
/// by numpy and one pass, without an intermediate `Vec` (which numpy would keep alive through a
/// Python object of its own).
fn array1<'py, T: numpy::Element>(
    py: Python<'py>,
    n: usize,
    fill: impl FnOnce(&mut [T]),
) -> PyResult<Bound<'py, PyArray1<T>>> {
    // SAFETY: the array is new and not yet shared with Python; `fill` writes every element of
    // the slice before it is returned (each caller writes the whole slice).
    let a = unsafe { PyArray1::<T>::new(py, n, false) };
    fill(unsafe { a.as_slice_mut() }.map_err(value_error)?);
    Ok(a)
}

fn array2<'py>(
    py: Python<'py>,
    dims: [usize; 2],
    src: &[f32],
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    // SAFETY: as in `array1`; `copy_from_slice` writes all `dims[0] · dims[1]` elements.
    let a = unsafe { PyArray2::<f32>::new(py, dims, false) };
    unsafe { a.as_slice_mut() }
        .map_err(value_error)?
        .copy_from_slice(src);
    Ok(a)
}

fn step_arrays<'py>(
    py: Python<'py>,
    out: &StepBatch,
    n: usize,
    d: usize,
) -> PyResult<StepArrays<'py>> {
    let obs = array2(py, [n, d], &out.obs[..n * d])?;
    // The flags' pass also notes whether any episode ended; the ended ones are looked for only
    // then.
    let mut any_done = 0u32;
    let reward = array1(py, n, |dst: &mut [f64]| {
        for (x, &r) in dst.iter_mut().zip(&out.reward) {
            *x = r as f64;
        }
    })?;
    let terminated = array1(py, n, |dst: &mut [bool]| {
        for ((x, &t), &u) in dst.iter_mut().zip(&out.terminated).zip(&out.truncated) {
            *x = t != 0;
            any_done |= t | u;
        }
    })?;
    let truncated = array1(py, n, |dst: &mut [bool]| {
        for (x, &u) in dst.iter_mut().zip(&out.truncated) {
            *x = u != 0;
        }
    })?;
    if any_done == 0 {
        return Ok((obs, reward, terminated, truncated, None));
    }
    let done: Vec<usize> = (0..n).filter(|&i| out.done(i)).collect();
    let k = done.len();
    let final_obs: Vec<f32> = done
        .iter()
        .flat_map(|&i| out.final_obs[i * d..(i + 1) * d].iter().copied())
        .collect();
    let final_obs = array2(py, [k, d], &final_obs)?;
    let ep_return = array1(py, k, |dst: &mut [f64]| {
        for (x, &i) in dst.iter_mut().zip(&done) {
            *x = out.episode_return[i] as f64;
        }
    })?;
    let ep_length = array1(py, k, |dst: &mut [u32]| {
        for (x, &i) in dst.iter_mut().zip(&done) {
            *x = out.episode_length[i];
        }
    })?;
    let done = array1(py, k, |dst: &mut [i64]| {
        for (x, &i) in dst.iter_mut().zip(&done) {
            *x = i as i64;
        }
    })?;
    Ok((
        obs,
        reward,
        terminated,
        truncated,
        Some((done, final_obs, ep_return, ep_length)),
    ))
}

#[pymethods]
impl RawVecEnv {
    /// `RawVecEnv(env_id, num_envs, seed, backend="cpu", max_episode_steps=None,
    /// precision="f32", reward="gymnasium", enable_wind=False, wind_power=15.0,
    /// turbulence_power=1.5, velocity_iterations=180, position_iterations=60)`
    #[new]
    #[pyo3(signature = (env_id, num_envs, seed, backend=None, max_episode_steps=None, precision=None,
        reward=None, enable_wind=None, wind_power=None, turbulence_power=None,
        velocity_iterations=None, position_iterations=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        env_id: &str,
        num_envs: usize,
        seed: u64,
        backend: Option<&str>,
        max_episode_steps: Option<u32>,
        precision: Option<&str>,
        reward: Option<&str>,
        enable_wind: Option<bool>,
        wind_power: Option<f32>,
        turbulence_power: Option<f32>,
        velocity_iterations: Option<u32>,
        position_iterations: Option<u32>,
    ) -> PyResult<Self> {
        let id = EnvId::parse(env_id).map_err(value_error)?;
        let acrobot_only = [
            ("precision", precision.is_some()),
            ("reward", reward.is_some()),
        ];
        let lunar_only = [
            ("enable_wind", enable_wind.is_some()),
            ("wind_power", wind_power.is_some()),
            ("turbulence_power", turbulence_power.is_some()),
            ("velocity_iterations", velocity_iterations.is_some()),
            ("position_iterations", position_iterations.is_some()),
        ];
        let not_here = if id == EnvId::Acrobot {
            &lunar_only[..]
        } else {
            &acrobot_only[..]
        };
        if let Some((name, _)) = not_here.iter().find(|(_, given)| *given) {
            return Err(value_error(format!(
                "option `{name}` does not apply to {id}"
            )));
        }
        let mut options = EnvOptions {
            max_episode_steps,
            ..EnvOptions::default()
        };
        if let Some(p) = precision {
            options.precision = p.parse::<Precision>().map_err(value_error)?;
        }
        if let Some(r) = reward {
            options.acrobot_reward = r.parse::<RewardKind>().map_err(value_error)?;
        }
        let d = LunarOptions::default();
        options.lunar = LunarOptions {
            enable_wind: enable_wind.unwrap_or(d.enable_wind),
            wind_power: wind_power.unwrap_or(d.wind_power),
            turbulence_power: turbulence_power.unwrap_or(d.turbulence_power),
            velocity_iterations: velocity_iterations.unwrap_or(d.velocity_iterations),
            position_iterations: position_iterations.unwrap_or(d.position_iterations),
            ..d
        };
        if id != EnvId::Acrobot {
            options.lunar.validate().map_err(value_error)?;
        }
        let (engine, note) = resolve(backend.unwrap_or("cpu"), id, &options)?;
        let batch = build(engine, id, num_envs, seed, &options)?;
        Ok(Self {
            batch: Mutex::new(batch),
            id,
            num_envs,
            options,
            engine,
            note,
            step_ns: AtomicU64::new(0),
            steps: AtomicU64::new(0),
        })
    }

    #[getter]
    fn env_id(&self) -> &'static str {
        self.id.as_str()
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// `"cpu"` or `"wgpu"`: the engine that steps the batch.
    #[getter]
    fn backend(&self) -> &'static str {
        match self.engine {
            Engine::Cpu => "cpu",
            Engine::Wgpu => "wgpu",
        }
    }

    /// The adapter of a `"wgpu"` batch, or why `backend="auto"` took the CPU.
    #[getter]
    fn backend_note(&self) -> &str {
        &self.note
    }

    #[getter(obs_dim)]
    fn get_obs_dim(&self) -> usize {
        self.obs_dim()
    }

    /// `("discrete", n, None, None)` or `("box", dim, low, high)`.
    #[getter]
    fn action_space(&self) -> (&'static str, usize, Option<f32>, Option<f32>) {
        match self.id.action_space() {
            ActionSpace::Discrete(n) => ("discrete", n, None, None),
            ActionSpace::Box { dim, low, high } => ("box", dim, Some(low), Some(high)),
        }
    }

    /// The episode time limit in steps.
    #[getter]
    fn max_episode_steps(&self) -> u32 {
        self.options.time_limit(self.id)
    }

    /// Reset every instance; with `seed`, rebuild the batch keyed by it first (instance i of a
    /// seed always starts the same). Returns the observations, `(num_envs, obs_dim)` float32.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let mut batch = self.lock()?;
        if let Some(s) = seed {
            *batch = build(self.engine, self.id, self.num_envs, s, &self.options)?;
        }
        batch.last = None;
        let b: &mut Batch = &mut batch;
        let obs = py.detach(|| b.reset()).map_err(PyRuntimeError::new_err)?;
        PyArray1::from_vec(py, obs).reshape([self.num_envs, self.obs_dim()])
    }

    /// One step of a discrete env; `actions` is `(num_envs,)` int64, each in `0..n` (checked here,
    /// naming the first instance out of range).
    fn step_discrete<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<StepArrays<'py>> {
        let given = actions.as_slice().map_err(value_error)?;
        let n = match self.id.action_space() {
            ActionSpace::Discrete(n) => n as i64,
            ActionSpace::Box { .. } => {
                return Err(value_error(format!("{} takes continuous actions", self.id)))
            }
        };
        if given.len() != self.num_envs {
            return Err(value_error(format!(
                "actions must have shape ({},), got ({},)",
                self.num_envs,
                given.len()
            )));
        }
        // The copy the GIL-free step reads and the range check in one branch-free pass (a
        // negative action is a huge u64); the first bad action is looked up only for the message.
        let mut bad = false;
        let copy: Vec<u32> = given
            .iter()
            .map(|&x| {
                bad |= x as u64 >= n as u64;
                x as u32
            })
            .collect();
        if bad {
            let (i, x) = given
                .iter()
                .enumerate()
                .find(|(_, &x)| !(0..n).contains(&x))
                .map_or((0, -1), |(i, &x)| (i, x));
            return Err(value_error(format!(
                "action {x} of env {i} is outside 0..{}",
                n - 1
            )));
        }
        self.step_with(py, LastActions::Discrete(copy))
    }

    /// One step of a continuous env; `actions` is `(num_envs, dim)` float32 (clipped to the box).
    fn step_continuous<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<StepArrays<'py>> {
        let a = actions.as_slice().map_err(value_error)?.to_vec();
        self.step_with(py, LastActions::Continuous(a))
    }

    /// Frames of instances `indices` as `vec-train render` draws them (Gymnasium's `rgb_array`:
    /// `(height, width, 3)` uint8 each), drawn with the GIL released.
    fn render<'py>(
        &self,
        py: Python<'py>,
        indices: Vec<usize>,
    ) -> PyResult<Vec<Bound<'py, PyArray3<u8>>>> {
        if let Some(&i) = indices.iter().find(|&&i| i >= self.num_envs) {
            return Err(value_error(format!(
                "render: env {i} is outside 0..{}",
                self.num_envs - 1
            )));
        }
        let mut batch = self.lock()?;
        // Acrobot on the device: its states read back once, then drawn as on the CPU.
        let device_states =
            match &mut batch.envs {
                Envs::Device(d) => match d
                    .acrobot_states()
                    .map_err(|e| value_error(format!("{e:#}")))?
                {
                    Some(st) => Some(st),
                    None => return Err(value_error(
                        "render: a lander's world on backend='wgpu' stays on the device, which \
                         does not draw it; make the env with backend='cpu' to render it",
                    )),
                },
                _ => None,
            };
        let batch = &*batch;
        let id = self.id;
        let frames = py
            .detach(|| -> Result<Vec<Frame>, String> {
                let model = Model::new();
                indices
                    .iter()
                    .map(|&i| {
                        let scene = match &batch.envs {
                            Envs::Acrobot(a) => FrameScene::Acrobot(a.state(i)),
                            Envs::Device(_) => match &device_states {
                                Some(st) => FrameScene::Acrobot(st[i].map(|x| x as f64)),
                                None => return Err("a lander on the device is not drawn".into()),
                            },
                            Envs::Lander(l) => {
                                let last = batch.last.as_ref().map(|a| match a {
                                    LastActions::Discrete(v) => Act::Discrete(v[i]),
                                    LastActions::Continuous(v) => {
                                        Act::Continuous([v[2 * i], v[2 * i + 1]])
                                    }
                                });
                                return frame_rgb(
                                    id,
                                    FrameScene::Lander {
                                        world: l.world(i),
                                        model: &model,
                                        last: last.as_ref(),
                                    },
                                    "",
                                )
                                .map_err(|e| format!("{e:#}"));
                            }
                        };
                        frame_rgb(id, scene, "").map_err(|e| format!("{e:#}"))
                    })
                    .collect()
            })
            .map_err(|e| PyRuntimeError::new_err(format!("render: {e}")))?;
        frames
            .into_iter()
            .map(|(rgb, (w, h))| PyArray1::from_vec(py, rgb).reshape([h as usize, w as usize, 3]))
            .collect()
    }

    /// Acrobot only: every instance's internal state `(θ1, θ2, dθ1, dθ2)`, `(num_envs, 4)` f64.
    fn acrobot_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let mut batch = self.lock()?;
        let flat: Vec<f64> = if let Envs::Device(d) = &mut batch.envs {
            // The device's f32 states, read back (Acrobot; None for a lander).
            match d
                .acrobot_states()
                .map_err(|e| value_error(format!("{e:#}")))?
            {
                Some(st) => st.iter().flat_map(|s| s.map(|x| x as f64)).collect(),
                None => {
                    return Err(value_error(format!(
                        "acrobot_state: the env is {}",
                        self.id
                    )))
                }
            }
        } else {
            let a = batch.acrobot(self.id, "acrobot_state")?;
            (0..self.num_envs).flat_map(|i| a.state(i)).collect()
        };
        PyArray1::from_vec(py, flat).reshape([self.num_envs, 4])
    }

    /// Acrobot only: overwrite every instance's state (a new episode starts from it).
    fn set_acrobot_state(&self, states: PyReadonlyArray2<'_, f64>) -> PyResult<()> {
        let shape = states.shape().to_vec();
        if shape != [self.num_envs, 4] {
            return Err(value_error(format!(
                "set_acrobot_state: expected shape ({}, 4), got {shape:?}",
                self.num_envs
            )));
        }
        let s = states.as_slice().map_err(value_error)?;
        // A NaN or infinite state would make every later observation NaN.
        if let Some(i) = s.iter().position(|x| !x.is_finite()) {
            return Err(value_error(format!(
                "set_acrobot_state: the state of instance {} holds {} (every value must be finite)",
                i / 4,
                s[i]
            )));
        }
        let mut batch = self.lock()?;
        let a = batch.acrobot(self.id, "set_acrobot_state")?;
        for (i, row) in s.chunks_exact(4).enumerate() {
            a.set_state(i, [row[0], row[1], row[2], row[3]]);
        }
        Ok(())
    }

    /// `(batched steps, seconds inside the Rust step)` since construction.
    #[getter]
    fn step_time(&self) -> (u64, f64) {
        (
            self.steps.load(Ordering::Relaxed),
            self.step_ns.load(Ordering::Relaxed) as f64 * 1e-9,
        )
    }

    /// The options the batch was built with, as a dict.
    fn options<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("max_episode_steps", self.options.time_limit(self.id))?;
        if self.id == EnvId::Acrobot {
            let p = match self.options.precision {
                Precision::F64 => "f64",
                Precision::F32 => "f32",
            };
            d.set_item("precision", p)?;
            let r = match self.options.acrobot_reward {
                RewardKind::Gymnasium => "gymnasium",
                RewardKind::PaperHeight => "paper-height",
            };
            d.set_item("reward", r)?;
        } else {
            let l = &self.options.lunar;
            d.set_item("enable_wind", l.enable_wind)?;
            d.set_item("wind_power", l.wind_power)?;
            d.set_item("turbulence_power", l.turbulence_power)?;
            d.set_item("velocity_iterations", l.velocity_iterations)?;
            d.set_item("position_iterations", l.position_iterations)?;
        }
        Ok(d)
    }
}

#[pymodule]
fn _vec_train(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<RawVecEnv>()?;
    m.add(
        "KNOWN_ENVS",
        EnvId::ALL.iter().map(|e| e.as_str()).collect::<Vec<_>>(),
    )?;
    Ok(())
}
