//! Reading a step's results back from the device as a future: awaited in a browser, whose
//! GPU maps a buffer only while the page's event loop runs, and blocked on natively.

use super::{device_error, GpuBackend};
use crate::backend::BackendError;
use std::future::Future;
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll, Waker};

/// What a buffer map's callback reports.
type MapResult = Result<(), wgpu::BufferAsyncError>;

impl GpuBackend {
    /// Submits `encoder` and reads `floats` floats back from `staging` into `out` once the
    /// map completes. Natively the device is waited on inside, so the future is ready when
    /// first polled (`pollster::block_on` of it is the blocking read); in a browser nothing
    /// may block, and the page's event loop completes the map while the caller awaits.
    pub(super) async fn submit_and_read(
        &self,
        encoder: wgpu::CommandEncoder,
        staging: &wgpu::Buffer,
        floats: usize,
        out: &mut [f32],
    ) -> Result<(), BackendError> {
        let index = self.queue.submit([encoder.finish()]);
        let mapped = Mapped::default();
        let report = mapped.clone();
        staging
            .slice(..(floats * 4) as u64)
            .map_async(wgpu::MapMode::Read, move |r| report.complete(r));
        let r = if cfg!(target_arch = "wasm32") {
            mapped.await
        } else {
            // The wait runs the map's callback, or it never will: no await that could hang.
            self.wait_for(index)?;
            mapped
                .take()
                .ok_or_else(|| BackendError::Device("the map callback never ran".to_string()))?
        };
        self.copy_mapped(r, staging, floats, out)
    }

    /// Blocks until the submission `index` has run.
    fn wait_for(&self, index: wgpu::SubmissionIndex) -> Result<(), BackendError> {
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(index),
                timeout: None,
            })
            .map_err(|e| device_error("waiting for the GPU", e))?;
        Ok(())
    }

    /// After the map's callback reported `mapped`, copies the first `floats` floats of
    /// `staging` into `out` and unmaps it; a device error raised while the work ran comes
    /// first.
    fn copy_mapped(
        &self,
        mapped: MapResult,
        staging: &wgpu::Buffer,
        floats: usize,
        out: &mut [f32],
    ) -> Result<(), BackendError> {
        self.take_device_error()?;
        mapped.map_err(|e| device_error("mapping the result buffer", e))?;
        {
            let view = staging
                .slice(..(floats * 4) as u64)
                .get_mapped_range()
                .map_err(|e| device_error("reading the result buffer", e))?;
            out[..floats].copy_from_slice(&bytemuck::cast_slice::<u8, f32>(&view)[..floats]);
        }
        staging.unmap();
        Ok(())
    }
}

/// A buffer map's outcome as a future: the map callback completes it, and the task that
/// awaits it is woken then.
#[derive(Clone, Default)]
struct Mapped(Arc<Mutex<MapState>>);

#[derive(Default)]
struct MapState {
    result: Option<MapResult>,
    waker: Option<Waker>,
}

impl Mapped {
    /// The outcome, when the callback has reported it.
    fn take(&self) -> Option<MapResult> {
        self.0
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .result
            .take()
    }

    fn complete(&self, r: MapResult) {
        let mut state = self.0.lock().unwrap_or_else(|p| p.into_inner());
        state.result = Some(r);
        if let Some(w) = state.waker.take() {
            w.wake();
        }
    }
}

impl Future for Mapped {
    type Output = MapResult;

    fn poll(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<MapResult> {
        let mut state = self.0.lock().unwrap_or_else(|p| p.into_inner());
        match state.result.take() {
            Some(r) => Poll::Ready(r),
            None => {
                state.waker = Some(cx.waker().clone());
                Poll::Pending
            }
        }
    }
}
