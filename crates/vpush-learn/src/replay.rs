//! The replay buffer: a ring of transitions, sampled uniformly, saved whole in a checkpoint.

use std::path::Path;

use candle_core::{Device, Tensor};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::params::{load_tensors, save_tensors};
use crate::LearnError;

/// A sampled minibatch, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Batch {
    /// Samples.
    pub len: usize,
    /// Observations (len x obs_dim).
    pub obs: Vec<f32>,
    /// Actions (len x act_dim).
    pub actions: Vec<f32>,
    /// Rewards.
    pub rewards: Vec<f32>,
    /// Next observations (len x obs_dim).
    pub next_obs: Vec<f32>,
    /// 1 where the episode terminated (no bootstrapping); a truncated episode still bootstraps.
    pub terminated: Vec<f32>,
}

/// A fixed-capacity ring of transitions.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    terminated: Vec<f32>,
    len: usize,
    next: usize,
}

impl ReplayBuffer {
    /// An empty buffer.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Result<Self, LearnError> {
        if capacity == 0 || obs_dim == 0 || act_dim == 0 || obs_dim > 4096 || act_dim > 4096 {
            return Err(LearnError::InvalidConfig(
                "replay buffer capacity must be positive and dimensions in [1, 4096]".into(),
            ));
        }
        // The sizes may come from a checkpoint file: estimate before allocating (a failed allocation aborts).
        let per_transition = 2 * obs_dim as u64 + act_dim as u64 + 2;
        vpush_core::check_allocation(
            &format!("a replay buffer of {capacity} transitions"),
            capacity as u64 * per_transition,
            4,
        )
        .map_err(|e| LearnError::InvalidConfig(e.to_string()))?;
        Ok(Self {
            capacity,
            obs_dim,
            act_dim,
            obs: vec![0.0; capacity * obs_dim],
            actions: vec![0.0; capacity * act_dim],
            rewards: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * obs_dim],
            terminated: vec![0.0; capacity],
            len: 0,
            next: 0,
        })
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Stores a transition, overwriting the oldest when full. Slices of the wrong length are an error.
    pub fn push(
        &mut self,
        obs: &[f32],
        action: &[f32],
        reward: f32,
        next_obs: &[f32],
        terminated: bool,
    ) -> Result<(), LearnError> {
        if obs.len() != self.obs_dim
            || next_obs.len() != self.obs_dim
            || action.len() != self.act_dim
        {
            return Err(LearnError::Data(format!(
                "transition of sizes {}/{}/{} for a buffer of {}/{}",
                obs.len(),
                action.len(),
                next_obs.len(),
                self.obs_dim,
                self.act_dim
            )));
        }
        let i = self.next;
        self.obs[i * self.obs_dim..(i + 1) * self.obs_dim].copy_from_slice(obs);
        self.next_obs[i * self.obs_dim..(i + 1) * self.obs_dim].copy_from_slice(next_obs);
        self.actions[i * self.act_dim..(i + 1) * self.act_dim].copy_from_slice(action);
        self.rewards[i] = reward;
        self.terminated[i] = if terminated { 1.0 } else { 0.0 };
        self.next = (self.next + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        Ok(())
    }

    /// `batch` transitions drawn uniformly with replacement.
    pub fn sample(&self, batch: usize, rng: &mut ChaCha8Rng) -> Result<Batch, LearnError> {
        if self.len == 0 {
            return Err(LearnError::Data("sampling an empty replay buffer".into()));
        }
        let (o, a) = (self.obs_dim, self.act_dim);
        let mut out = Batch {
            len: batch,
            obs: Vec::with_capacity(batch * o),
            actions: Vec::with_capacity(batch * a),
            rewards: Vec::with_capacity(batch),
            next_obs: Vec::with_capacity(batch * o),
            terminated: Vec::with_capacity(batch),
        };
        for _ in 0..batch {
            let i = rng.random_range(0..self.len);
            out.obs.extend_from_slice(&self.obs[i * o..(i + 1) * o]);
            out.next_obs
                .extend_from_slice(&self.next_obs[i * o..(i + 1) * o]);
            out.actions
                .extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            out.rewards.push(self.rewards[i]);
            out.terminated.push(self.terminated[i]);
        }
        Ok(out)
    }

    /// Writes the filled part of the buffer and its ring position to a safetensors file.
    pub fn save(&self, path: &Path) -> Result<(), LearnError> {
        let dev = &Device::Cpu;
        let n = self.len;
        let (o, a) = (self.obs_dim, self.act_dim);
        let rows = |v: &[f32], w: usize| Tensor::from_slice(&v[..n * w], (n, w), dev);
        let tensors = vec![
            ("obs".to_string(), rows(&self.obs, o)?),
            ("actions".to_string(), rows(&self.actions, a)?),
            ("rewards".to_string(), rows(&self.rewards, 1)?),
            ("next_obs".to_string(), rows(&self.next_obs, o)?),
            ("terminated".to_string(), rows(&self.terminated, 1)?),
            (
                "meta".to_string(),
                Tensor::new(
                    &[
                        self.capacity as i64,
                        o as i64,
                        a as i64,
                        n as i64,
                        self.next as i64,
                    ],
                    dev,
                )?,
            ),
        ];
        save_tensors(tensors, path)
    }

    /// Reads a buffer written by [`Self::save`].
    pub fn load(path: &Path) -> Result<Self, LearnError> {
        let t = load_tensors(path)?;
        let get = |k: &str| {
            t.get(k)
                .ok_or_else(|| LearnError::checkpoint(path, format!("no tensor '{k}'")))
        };
        let meta = get("meta")?.to_vec1::<i64>()?;
        let [capacity, o, a, n, next] = <[i64; 5]>::try_from(meta)
            .map_err(|_| LearnError::checkpoint(path, "meta is not 5 values"))?
            .map(|v| v.max(0) as usize);
        let mut buffer = Self::new(capacity, o, a)?;
        if n > capacity || next >= capacity {
            return Err(LearnError::checkpoint(
                path,
                "buffer positions out of range",
            ));
        }
        let fill = |dst: &mut Vec<f32>, k: &str, w: usize| -> Result<(), LearnError> {
            let v = get(k)?.flatten_all()?.to_vec1::<f32>()?;
            if v.len() != n * w {
                return Err(LearnError::checkpoint(
                    path,
                    format!("'{k}' has the wrong size"),
                ));
            }
            dst[..n * w].copy_from_slice(&v);
            Ok(())
        };
        fill(&mut buffer.obs, "obs", o)?;
        fill(&mut buffer.actions, "actions", a)?;
        fill(&mut buffer.rewards, "rewards", 1)?;
        fill(&mut buffer.next_obs, "next_obs", o)?;
        fill(&mut buffer.terminated, "terminated", 1)?;
        buffer.len = n;
        buffer.next = next;
        Ok(buffer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_ring_overwrites_the_oldest_and_a_saved_buffer_samples_the_same() {
        let mut buffer = ReplayBuffer::new(3, 2, 1).expect("buffer");
        for k in 0..5 {
            let v = k as f32;
            buffer
                .push(&[v, v], &[v], v, &[v + 1.0, v + 1.0], k == 4)
                .expect("push");
        }
        assert_eq!(buffer.len(), 3);
        let batch = buffer
            .sample(50, &mut ChaCha8Rng::seed_from_u64(1))
            .expect("sample");
        assert!(
            batch.rewards.iter().all(|r| *r >= 2.0),
            "0 and 1 were overwritten"
        );
        let dir = std::env::temp_dir().join(format!("vpush-replay-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("replay.safetensors");
        buffer.save(&path).expect("save");
        let loaded = ReplayBuffer::load(&path).expect("load");
        assert_eq!(loaded, buffer);
        assert!(buffer
            .push(&[1.0], &[1.0], 0.0, &[1.0, 1.0], false)
            .is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
