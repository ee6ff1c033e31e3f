//! Plain C-ABI exports of the [`engine`](crate::engine) API, for the WebAssembly build
//! (`wasm32-unknown-unknown`, no wasm-bindgen) and for C callers (feature `ffi`).
//!
//! Memory: the host allocates input and output buffers inside the module with [`sac_alloc`] and
//! releases them with [`sac_free`] (8-byte aligned, so `Float32Array` views work). Opening
//! copies the input bytes, so the host may free them right after [`sac_open_glb`] /
//! [`sac_open_gltf`]. Handles are opaque pointers; a null handle means failure, and
//! [`sac_error_ptr`] / [`sac_error_len`] then give a UTF-8 message.
//!
//! Status codes: functions returning `i32` give ≥ 0 on success (a frame index or 0) and
//! [`SAC_END`] / [`SAC_ERROR`] otherwise.
//!
//! Every function taking a handle requires one returned by an open function and not yet passed
//! to [`sac_close`]; pointers with lengths must describe memory the caller owns. Those are the
//! only contracts the host must keep; everything read from the file is checked.

#![allow(unsafe_code)]

use crate::engine::{Asset, Player};
use crate::DecodeError;
use std::alloc::Layout;
use std::cell::RefCell;

/// No more frames.
pub const SAC_END: i32 = -1;
/// The call failed; see [`sac_error_ptr`].
pub const SAC_ERROR: i32 = -2;

const ALIGN: usize = 8;

thread_local! {
    static LAST_ERROR: RefCell<String> = const { RefCell::new(String::new()) };
}

fn set_error(msg: String) {
    LAST_ERROR.with(|e| *e.borrow_mut() = msg);
}

/// An open asset: the copied input bytes, the asset borrowing them, and one optional player per
/// clip borrowing the asset. Fields drop in reverse dependency order in [`Drop`].
pub struct SacAsset {
    players: Vec<Option<Player<'static>>>,
    asset: *mut Asset<'static>,
    /// Owned copies of the input (GLB file, or each glTF buffer), reclaimed after `asset`.
    bytes: Vec<*mut [u8]>,
    /// `engine::Asset::clips` as JSON, kept so the host can read it from module memory.
    clips_json: String,
}

impl Drop for SacAsset {
    fn drop(&mut self) {
        self.players.clear();
        // SAFETY: `asset` and `bytes` came from Box::into_raw in `finish_open` and are
        // released exactly once, here, after every player that borrows them.
        unsafe {
            drop(Box::from_raw(self.asset));
            for b in self.bytes.drain(..) {
                drop(Box::from_raw(b));
            }
        }
    }
}

impl SacAsset {
    fn asset(&self) -> &Asset<'static> {
        // SAFETY: `asset` is valid from construction until Drop.
        unsafe { &*self.asset }
    }

    fn player(&mut self, clip: usize) -> Result<&mut Player<'static>, DecodeError> {
        let count = self.players.len();
        let slot = self.players.get_mut(clip).ok_or(DecodeError::BadCount {
            what: "clip index",
            value: clip as u64,
            limit: count as u64,
        })?;
        if slot.is_none() {
            // SAFETY: the asset outlives its players (see Drop).
            let asset: &'static Asset<'static> = unsafe { &*self.asset };
            *slot = Some(asset.player(clip)?);
        }
        Ok(slot.as_mut().expect("player just opened"))
    }
}

/// Copy `len` bytes at `ptr` into a leaked box (null / zero length gives an empty slice).
///
/// # Safety
/// `ptr` must point to `len` readable bytes when `len > 0`.
unsafe fn copy_in(ptr: *const u8, len: usize) -> *mut [u8] {
    let slice: &[u8] = if len == 0 || ptr.is_null() {
        &[]
    } else {
        std::slice::from_raw_parts(ptr, len)
    };
    Box::into_raw(slice.to_vec().into_boxed_slice())
}

fn clips_json(asset: &Asset<'_>) -> String {
    let clips: Vec<serde_json::Value> = asset
        .clips()
        .iter()
        .map(|c| {
            serde_json::json!({
                "name": c.name,
                "mesh": c.mesh,
                "primitive": c.primitive,
                "node": c.node,
                "frameCount": c.frame_count,
                "frameRate": c.frame_rate,
                "vertexCount": c.vertex_count,
                "codecVertexCount": c.codec_vertex_count,
                "firstFrame": c.first_frame,
                "basis": c.basis.as_str(),
                "normals": match c.normals {
                    crate::gltf::NormalSource::Computed => "computed",
                    crate::gltf::NormalSource::MorphTargets => "morphTargets",
                },
                "interpolation": match c.interpolation {
                    crate::gltf::FrameInterpolation::Step => "STEP",
                    crate::gltf::FrameInterpolation::Linear => "LINEAR",
                },
                "duration": c.duration(),
            })
        })
        .collect();
    serde_json::Value::Array(clips).to_string()
}

fn finish_open(
    bytes: Vec<*mut [u8]>,
    open: impl FnOnce(&[&'static [u8]]) -> Result<Asset<'static>, DecodeError>,
) -> *mut SacAsset {
    // SAFETY: each pointer comes from copy_in and stays valid until SacAsset's Drop (or the
    // error path below), after everything borrowing it is gone.
    let slices: Vec<&'static [u8]> = bytes.iter().map(|&p| unsafe { &*p }).collect();
    let result = open(&slices);
    drop(slices);
    match result {
        Ok(asset) => {
            let players = (0..asset.clips().len()).map(|_| None).collect();
            let clips_json = clips_json(&asset);
            Box::into_raw(Box::new(SacAsset {
                players,
                asset: Box::into_raw(Box::new(asset)),
                bytes,
                clips_json,
            }))
        }
        Err(e) => {
            set_error(e.to_string());
            for b in bytes {
                // SAFETY: from copy_in; the failed open left nothing borrowing it.
                unsafe { drop(Box::from_raw(b)) };
            }
            std::ptr::null_mut()
        }
    }
}

/// Allocate `len` bytes (8-byte aligned) in module memory; null when `len` is 0 or too large.
#[no_mangle]
pub extern "C" fn sac_alloc(len: usize) -> *mut u8 {
    match Layout::from_size_align(len, ALIGN) {
        Ok(layout) if len > 0 => unsafe { std::alloc::alloc(layout) },
        _ => std::ptr::null_mut(),
    }
}

/// Free memory from [`sac_alloc`] with the same `len`.
///
/// # Safety
/// `ptr` must come from `sac_alloc(len)` and not be freed twice.
#[no_mangle]
pub unsafe extern "C" fn sac_free(ptr: *mut u8, len: usize) {
    if let (false, Ok(layout)) = (ptr.is_null(), Layout::from_size_align(len, ALIGN)) {
        std::alloc::dealloc(ptr, layout);
    }
}

/// UTF-8 bytes of the last error message (valid until the next failing call).
#[no_mangle]
pub extern "C" fn sac_error_ptr() -> *const u8 {
    LAST_ERROR.with(|e| e.borrow().as_ptr())
}

/// Length in bytes of the last error message.
#[no_mangle]
pub extern "C" fn sac_error_len() -> usize {
    LAST_ERROR.with(|e| e.borrow().len())
}

/// Open a GLB file (`len` bytes at `ptr`, copied). Null on error.
///
/// # Safety
/// `ptr` must point to `len` readable bytes.
#[no_mangle]
pub unsafe extern "C" fn sac_open_glb(ptr: *const u8, len: usize) -> *mut SacAsset {
    let bytes = vec![copy_in(ptr, len)];
    finish_open(bytes, |b| Asset::from_glb(b[0]))
}

/// Open a glTF JSON document with `count` buffers: `buffer_ptrs[k]`, `buffer_lens[k]` are the
/// bytes of glTF buffer k (all copied). Null on error.
///
/// # Safety
/// `json` must point to `json_len` bytes; `buffer_ptrs` and `buffer_lens` to `count` entries
/// each, every buffer pointer to its length in bytes.
#[no_mangle]
pub unsafe extern "C" fn sac_open_gltf(
    json: *const u8,
    json_len: usize,
    buffer_ptrs: *const *const u8,
    buffer_lens: *const usize,
    count: usize,
) -> *mut SacAsset {
    let text = copy_in(json, json_len);
    let mut bytes = Vec::with_capacity(count + 1);
    if count > 0 && !(buffer_ptrs.is_null() || buffer_lens.is_null()) {
        let ptrs = std::slice::from_raw_parts(buffer_ptrs, count);
        let lens = std::slice::from_raw_parts(buffer_lens, count);
        for (&p, &n) in ptrs.iter().zip(lens) {
            bytes.push(copy_in(p, n));
        }
    }
    bytes.push(text);
    finish_open(bytes, |b| {
        let (text, bufs) = b.split_last().expect("json pushed last");
        Asset::from_gltf(text, bufs)
    })
}

/// Close an asset and every player opened on it.
///
/// # Safety
/// `asset` must be null or a live handle; it is invalid afterwards.
#[no_mangle]
pub unsafe extern "C" fn sac_close(asset: *mut SacAsset) {
    if !asset.is_null() {
        drop(Box::from_raw(asset));
    }
}

/// The clips as a JSON array (`name`, `mesh`, `primitive`, `node`, `frameCount`, `firstFrame`,
/// `frameRate`, `vertexCount` (glTF vertices), `codecVertexCount`, `basis`, `normals`
/// (`"computed"` or `"morphTargets"`), `interpolation` (`"STEP"` or `"LINEAR"`), `duration` in
/// seconds); pointer to UTF-8 bytes owned by the asset.
///
/// # Safety
/// `asset` must be a live handle.
#[no_mangle]
pub unsafe extern "C" fn sac_clips_json_ptr(asset: *const SacAsset) -> *const u8 {
    (*asset).clips_json.as_str().as_ptr()
}

/// Length of [`sac_clips_json_ptr`]'s text.
///
/// # Safety
/// `asset` must be a live handle.
#[no_mangle]
pub unsafe extern "C" fn sac_clips_json_len(asset: *const SacAsset) -> usize {
    (*asset).clips_json.as_str().len()
}

/// Number of clips.
///
/// # Safety
/// `asset` must be a live handle.
#[no_mangle]
pub unsafe extern "C" fn sac_clip_count(asset: *const SacAsset) -> usize {
    (&*asset).asset().clips().len()
}

/// Vertices of clip `clip` (frames are 3× as many floats); 0 for a bad index.
///
/// # Safety
/// `asset` must be a live handle.
#[no_mangle]
pub unsafe extern "C" fn sac_clip_vertex_count(asset: *const SacAsset, clip: usize) -> usize {
    (&*asset)
        .asset()
        .clips()
        .get(clip)
        .map_or(0, |c| c.vertex_count)
}

/// Frames of clip `clip` (frame 0 included); 0 for a bad index.
///
/// # Safety
/// `asset` must be a live handle.
#[no_mangle]
pub unsafe extern "C" fn sac_clip_frame_count(asset: *const SacAsset, clip: usize) -> usize {
    (&*asset)
        .asset()
        .clips()
        .get(clip)
        .map_or(0, |c| c.frame_count)
}

/// Open the player of clip `clip` now (basis + factorization: the slow step). Frame calls open
/// it on first use anyway; this lets the host pay the cost at load time. 0 or [`SAC_ERROR`].
///
/// # Safety
/// `asset` must be a live handle.
#[no_mangle]
pub unsafe extern "C" fn sac_clip_open(asset: *mut SacAsset, clip: usize) -> i32 {
    status(handle(asset).and_then(|a| a.player(clip)).map(|_| 0))
}

/// Derive the basis (sparse eigen-solve) and the Poisson factorization of a generated
/// 32 × 32 grid and discard them: the work opening a clip does, on a mesh small enough to take
/// milliseconds natively. A WebAssembly engine runs a fresh module in its baseline tier and
/// recompiles a function only after it has run for a while (no on-stack replacement for
/// wasm), so the eigen-solver's one long call on a real mesh would stay in baseline code;
/// after this call it runs optimized. 0 or [`SAC_ERROR`].
#[no_mangle]
pub extern "C" fn sac_warm_up() -> i32 {
    const SIDE: u32 = 32;
    let mut positions = Vec::with_capacity((SIDE * SIDE) as usize);
    for y in 0..SIDE {
        for x in 0..SIDE {
            let (u, v) = (f64::from(x) / 31.0, f64::from(y) / 31.0);
            positions.push([u, v, 0.1 * (6.0 * u).sin() * (5.0 * v).cos()]);
        }
    }
    let mut triangles = Vec::with_capacity((2 * (SIDE - 1) * (SIDE - 1)) as usize);
    for y in 0..SIDE - 1 {
        for x in 0..SIDE - 1 {
            let i = y * SIDE + x;
            triangles.push([i, i + 1, i + SIDE]);
            triangles.push([i + 1, i + SIDE + 1, i + SIDE]);
        }
    }
    let work = || -> Result<i32, DecodeError> {
        crate::basis::Basis::derive(&positions, &triangles, 24)?;
        let topology = crate::mesh::Topology::new(positions.len(), &triangles)?;
        crate::poisson::PoissonSolver::new(&topology, &positions)?;
        Ok(0)
    };
    status(work())
}

/// The asset behind a handle; a null handle is an error rather than a crash.
///
/// # Safety
/// `asset` must be null or a live handle not otherwise borrowed during the call.
unsafe fn handle<'b>(asset: *mut SacAsset) -> Result<&'b mut SacAsset, DecodeError> {
    asset.as_mut().ok_or(DecodeError::BadValue {
        what: "asset handle",
        detail: "null".into(),
    })
}

unsafe fn out_slice<'b>(ptr: *mut f32, len: usize) -> Option<&'b mut [f32]> {
    if ptr.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts_mut(ptr, len))
    }
}

fn status(r: Result<i32, DecodeError>) -> i32 {
    match r {
        Ok(v) => v,
        Err(e) => {
            set_error(e.to_string());
            SAC_ERROR
        }
    }
}

fn frame_index(i: usize) -> Result<i32, DecodeError> {
    i32::try_from(i).map_err(|_| DecodeError::BadCount {
        what: "frame index",
        value: i as u64,
        limit: i32::MAX as u64,
    })
}

/// Decode the next frame of `clip` into `positions` (`len` floats = 3 × vertex count) and, when
/// `normals` is not null, its unit normals (also `len` floats). Returns the frame index,
/// [`SAC_END`] after the last frame, or [`SAC_ERROR`].
///
/// # Safety
/// `asset` must be a live handle; `positions` (and `normals` unless null) must point to `len`
/// writable floats.
#[no_mangle]
pub unsafe extern "C" fn sac_next_frame(
    asset: *mut SacAsset,
    clip: usize,
    positions: *mut f32,
    normals: *mut f32,
    len: usize,
) -> i32 {
    let Some(pos) = out_slice(positions, len) else {
        set_error("null position buffer".into());
        return SAC_ERROR;
    };
    let nrm = out_slice(normals, len);
    status(handle(asset).and_then(|a| a.player(clip)).and_then(|p| {
        match p.next_frame_into(pos, nrm)? {
            Some(i) => frame_index(i),
            None => Ok(SAC_END),
        }
    }))
}

/// Write frame `frame` of `clip` (random access: seeks to the nearest seek point at or before
/// it, then decodes forward). Returns `frame` or [`SAC_ERROR`]. Buffers as in
/// [`sac_next_frame`].
///
/// # Safety
/// As [`sac_next_frame`].
#[no_mangle]
pub unsafe extern "C" fn sac_frame(
    asset: *mut SacAsset,
    clip: usize,
    frame: usize,
    positions: *mut f32,
    normals: *mut f32,
    len: usize,
) -> i32 {
    let Some(pos) = out_slice(positions, len) else {
        set_error("null position buffer".into());
        return SAC_ERROR;
    };
    let nrm = out_slice(normals, len);
    status(handle(asset).and_then(|a| a.player(clip)).and_then(|p| {
        p.frame_into(frame, pos, nrm)
            .and_then(|_| frame_index(frame))
    }))
}
