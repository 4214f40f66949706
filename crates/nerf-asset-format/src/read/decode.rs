//! Decode scheduling: every node's small fields first, the file-wide byte limit next, then
//! every payload decoded in parallel into its typed buffer, and each node assembled.

use super::node::{assemble, read_small};
use crate::asset::{Asset, EXTENSION_NAME};
use crate::fields::{type_name, Fields};
use crate::limits::Limits;
use crate::payload::{self, DecodeError};
use crate::problem::{Code, Report};
use half::f16;
use rayon::prelude::*;
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};

/// Element type of a payload.
#[derive(Debug, Clone, Copy)]
pub(super) enum Elem {
    F16,
    F32,
    U8,
    I32,
}

impl Elem {
    fn size(self) -> u64 {
        match self {
            Elem::U8 => 1,
            Elem::F16 => 2,
            Elem::F32 | Elem::I32 => 4,
        }
    }
}

pub(super) enum Decoded {
    F16(Vec<f16>),
    F32(Vec<f32>),
    U8(Vec<u8>),
    I32(Vec<i32>),
}

/// One payload to decode once every shape has passed the limits.
pub(super) struct Job {
    node: usize,
    key: String,
    data: String,
    elem: Elem,
    count: usize,
    shape: Vec<u64>,
    shape_key: String,
}

type JobResult = (usize, String, Result<Decoded, (Code, String)>);
pub(super) type NodeOut = (usize, Asset, BTreeSet<String>);

pub(super) fn decode_nodes(
    exts: Vec<(usize, Value)>,
    limits: &Limits,
    report: &mut Report,
) -> Vec<NodeOut> {
    let mut pendings = Vec::new();
    let mut jobs = Vec::new();
    let mut total_bytes: u64 = 0;
    let mut limit_hit = false;
    for (node_index, ext) in exts {
        let base = format!("nodes[{node_index}].extensions.{EXTENSION_NAME}");
        let Value::Object(map) = ext else {
            report.add(
                base,
                Code::WrongType,
                format!("expected an object, found {}", type_name(&ext)),
            );
            continue;
        };
        let mut f = Fields::new(map, base, report);
        let mut node_jobs = Vec::new();
        let mut pending = read_small(&mut f, node_index, limits, &mut node_jobs, &mut limit_hit);
        for j in &mut node_jobs {
            j.node = pendings.len();
            total_bytes = total_bytes.saturating_add(j.count as u64 * j.elem.size());
        }
        pending.unknown = f.unknown();
        pending.broken = std::mem::take(&mut f.broken);
        pendings.push(pending);
        jobs.extend(node_jobs);
    }
    if total_bytes > limits.max_total_bytes {
        report.add(
            "",
            Code::LimitExceeded,
            format!(
                "the file would decode to {total_bytes} bytes, over the limit of {}",
                limits.max_total_bytes
            ),
        );
        limit_hit = true;
    }
    if limit_hit {
        // SEMANTICS.md section 1: nothing is decoded unless every shape passed.
        return Vec::new();
    }

    let results: Vec<JobResult> = jobs
        .into_par_iter()
        .map(|job| {
            let r = decode_job(&job);
            (job.node, job.key, r)
        })
        .collect();

    let mut decoded: Vec<BTreeMap<String, Decoded>> =
        pendings.iter().map(|_| BTreeMap::new()).collect();
    for (node, key, r) in results {
        match r {
            Ok(d) => {
                decoded[node].insert(key, d);
            }
            Err((code, msg)) => {
                let p = &mut pendings[node];
                report.add(format!("{}.{key}", p.base), code, msg);
                p.broken.insert(key);
            }
        }
    }
    pendings
        .into_iter()
        .zip(decoded)
        .map(|(p, d)| assemble(p, d))
        .collect()
}

fn decode_job(job: &Job) -> Result<Decoded, (Code, String)> {
    // Bounded memory: nothing is allocated for a payload that cannot fill its buffer.
    let expected = job.count.saturating_mul(job.elem.size() as usize);
    let (decoded, r) = match payload::precheck(&job.data, expected) {
        Err(e) => (Decoded::U8(Vec::new()), Err(e)),
        Ok(()) => decode_typed(job),
    };
    match r {
        Ok(_) => Ok(decoded),
        Err(e) => {
            let msg = match &e {
                DecodeError::Base64(m) | DecodeError::Compression(m) => m.clone(),
                DecodeError::Length { actual } => {
                    let size = job.elem.size() as usize;
                    let dims: Vec<String> = job.shape.iter().map(u64::to_string).collect();
                    let have = if actual % size == 0 {
                        format!("length {}", actual / size)
                    } else {
                        format!("{actual} bytes (not a whole number of {size}-byte values)")
                    };
                    let product = if dims.len() > 1 {
                        format!(" = {}", dims.join(" x "))
                    } else {
                        String::new()
                    };
                    format!(
                        "{have}, expected {}{product} ({} {:?})",
                        job.count, job.shape_key, job.shape
                    )
                }
            };
            Err((e.code(), msg))
        }
    }
}

/// Decodes a payload that passed [`payload::precheck`] into its final, typed buffer.
fn decode_typed(job: &Job) -> (Decoded, Result<payload::Compressed, DecodeError>) {
    // The buffer is viewed as bytes; the view of an aligned typed Vec as u8 is always
    // valid, unlike the reverse on payload bytes.
    let n = job.count;
    match job.elem {
        Elem::U8 => {
            let mut v = vec![0u8; n];
            let r = payload::decode_into(&job.data, &mut v);
            (Decoded::U8(v), r)
        }
        Elem::F16 => {
            let mut v = vec![f16::ZERO; n];
            let r = payload::decode_into(&job.data, bytemuck::cast_slice_mut(&mut v));
            if cfg!(target_endian = "big") {
                v.iter_mut()
                    .for_each(|x| *x = f16::from_bits(u16::from_le(x.to_bits())));
            }
            (Decoded::F16(v), r)
        }
        Elem::F32 => {
            let mut v = vec![0f32; n];
            let r = payload::decode_into(&job.data, bytemuck::cast_slice_mut(&mut v));
            if cfg!(target_endian = "big") {
                v.iter_mut()
                    .for_each(|x| *x = f32::from_bits(u32::from_le(x.to_bits())));
            }
            (Decoded::F32(v), r)
        }
        Elem::I32 => {
            let mut v = vec![0i32; n];
            let r = payload::decode_into(&job.data, bytemuck::cast_slice_mut(&mut v));
            if cfg!(target_endian = "big") {
                v.iter_mut().for_each(|x| *x = i32::from_le(*x));
            }
            (Decoded::I32(v), r)
        }
    }
}

/// Product of a shape, or `None` on overflow.
pub(super) fn product(shape: &[u64]) -> Option<u64> {
    shape.iter().try_fold(1u64, |a, &b| a.checked_mul(b))
}

pub(super) fn add_job(
    jobs: &mut Vec<Job>,
    key: &str,
    shape_key: &str,
    shape: &[u64],
    elem: Elem,
    data: Option<String>,
) {
    let Some(data) = data else { return };
    // Callers checked the product against a limit; usize is 64-bit on supported targets.
    let count = product(shape).unwrap_or(0) as usize;
    jobs.push(Job {
        node: 0,
        key: key.to_string(),
        data,
        elem,
        count,
        shape: shape.to_vec(),
        shape_key: shape_key.to_string(),
    });
}
