//! `quadmppi adapters`: the wgpu adapters found and the one `auto` takes.

use super::*;

#[derive(Args)]
pub(crate) struct AdaptersArgs {
    /// Print one JSON object instead of the readable list.
    #[arg(long)]
    json: bool,
}

pub(crate) fn run_adapters(args: AdaptersArgs) -> Result<(), CliError> {
    use quadmppi::backend::gpu::adapters::{enumerate, explain_choice, instance, AdapterReport};
    let found = enumerate(&instance());
    let reports: Vec<AdapterReport> = found.iter().map(AdapterReport::of).collect();
    let (auto, auto_why) = explain_choice(&found, true);
    let (gpu, gpu_why) = explain_choice(&found, false);
    let auto_text = match auto {
        Some(i) => format!("gpu on adapter {i}: {auto_why}"),
        None => format!("cpu: {auto_why}"),
    };
    let gpu_text = match gpu {
        Some(i) => format!("adapter {i}: {gpu_why}"),
        None => format!("none: {gpu_why}"),
    };
    if args.json {
        let v = serde_json::json!({
            "adapters": reports,
            "auto": { "backend": if auto.is_some() { "gpu" } else { "cpu" }, "adapter_index": auto, "reason": auto_why },
            "gpu": { "adapter_index": gpu, "reason": gpu_why },
        });
        println!("{v}");
        return Ok(());
    }
    if reports.is_empty() {
        println!("no wgpu adapters found");
    }
    for (i, r) in reports.iter().enumerate() {
        println!(
            "[{i}] {} — {} {}, driver {} ({})\n    max_storage_buffer_binding_size {} B, max_buffer_size {} B, \
             max_compute_workgroups_per_dimension {}, max_compute_invocations_per_workgroup {}, timestamp_query {}",
            r.name,
            r.backend,
            r.device_type,
            if r.driver.is_empty() { "-" } else { &r.driver },
            r.driver_info,
            r.max_storage_buffer_binding_size,
            r.max_buffer_size,
            r.max_compute_workgroups_per_dimension,
            r.max_compute_invocations_per_workgroup,
            r.timestamp_query
        );
    }
    println!("--backend auto picks {auto_text}");
    println!("--backend gpu picks {gpu_text}");
    Ok(())
}
