//! `auvmc k8s`: the Kubernetes manifests that run a study's shards as an Indexed Job (one pod per
//! completion index, each `auvmc run --shard auto`, M from `AUVMC_SHARDS`), and, with `--merge`,
//! the Job that merges them. The study travels in a ConfigMap; the shards and the merged run live
//! on a shared volume (a PersistentVolumeClaim that every pod mounts).

use super::{refuse, shell_quote};
use crate::study::Study;
use anyhow::{Context, Result};
use serde_json::{json, Value};

/// Where the pods see the study (the ConfigMap's mount).
pub const STUDY_MOUNT: &str = "/etc/auvmc";
/// Where the pods see the shared volume.
pub const DATA_MOUNT: &str = "/data";

/// The flags of `auvmc k8s`.
#[derive(Debug, Clone)]
pub struct K8sOptions {
    /// M (completions).
    pub shards: u32,
    /// The container image (with `auvmc` on its PATH and `/bin/sh`).
    pub image: String,
    /// Pods running at once (default: M).
    pub parallelism: Option<u32>,
    /// The PersistentVolumeClaim mounted at `/data` in every pod (ReadWriteMany).
    pub pvc: String,
    /// The objects' name (default `auvmc-<study name>`).
    pub name: Option<String>,
    /// GPUs per pod (`nvidia.com/gpu` limit).
    pub gpus_per_pod: Option<u32>,
    /// CPUs per pod (request and limit; also `--threads`).
    pub cpus_per_pod: Option<u32>,
    /// `--backend` of the shard runs.
    pub backend: String,
    /// Print the merge Job instead of the ConfigMap and the Indexed Job.
    pub merge: bool,
}

/// A DNS-1123 name: lower-case letters, digits and `-`, at most 40 characters (room for the
/// suffixes Kubernetes adds to pod names).
fn dns_name(s: &str) -> String {
    let mut out = String::new();
    for c in s.chars() {
        let c = c.to_ascii_lowercase();
        if c.is_ascii_lowercase() || c.is_ascii_digit() {
            out.push(c);
        } else if !out.ends_with('-') {
            out.push('-');
        }
    }
    let out: String = out.trim_matches('-').chars().take(40).collect();
    out.trim_end_matches('-').to_string()
}

/// The name of the objects.
fn base_name(study: &Study, o: &K8sOptions) -> Result<String> {
    match &o.name {
        Some(n) => {
            if dns_name(n) != *n || n.is_empty() {
                refuse!("--name {n:?}: expected lower-case letters, digits and -, at most 40 characters, starting and ending with a letter or digit");
            }
            Ok(n.clone())
        }
        None => Ok(format!("auvmc-{}", dns_name(&study.name))
            .trim_end_matches('-')
            .to_string()),
    }
}

/// The run's folder on the shared volume.
pub fn data_dir(name: &str) -> String {
    format!("{DATA_MOUNT}/{name}")
}

fn resources(o: &K8sOptions) -> Value {
    let mut limits = serde_json::Map::new();
    let mut requests = serde_json::Map::new();
    if let Some(c) = o.cpus_per_pod {
        limits.insert("cpu".into(), json!(c.to_string()));
        requests.insert("cpu".into(), json!(c.to_string()));
    }
    if let Some(g) = o.gpus_per_pod {
        limits.insert("nvidia.com/gpu".into(), json!(g));
    }
    json!({ "limits": limits, "requests": requests })
}

fn volumes(name: &str, o: &K8sOptions) -> Value {
    json!([
        { "name": "data", "persistentVolumeClaim": { "claimName": o.pvc } },
        { "name": "study", "configMap": { "name": format!("{name}-study") } },
    ])
}

fn mounts() -> Value {
    json!([
        { "name": "data", "mountPath": DATA_MOUNT },
        { "name": "study", "mountPath": STUDY_MOUNT, "readOnly": true },
    ])
}

/// The documents to print, in order (ConfigMap and Indexed Job, or the merge Job).
pub fn manifests(study: &Study, o: &K8sOptions) -> Result<Vec<Value>> {
    super::shard::Shard::new(0, o.shards)?.check_fits(study.samples)?;
    if o.image.trim().is_empty() || o.image.chars().any(char::is_whitespace) {
        refuse!(
            "--image {:?}: expected an image reference such as registry.example.org/auvmc:0.1.0",
            o.image
        );
    }
    if o.pvc.is_empty() || dns_name(&o.pvc) != o.pvc {
        refuse!("--pvc {:?}: expected the name of a PersistentVolumeClaim (lower-case letters, digits, -)", o.pvc);
    }
    if o.parallelism == Some(0) || o.cpus_per_pod == Some(0) || o.gpus_per_pod == Some(0) {
        refuse!("--parallelism, --cpus-per-pod and --gpus-per-pod take a count of at least 1");
    }
    if !["auto", "gpu", "cpu"].contains(&o.backend.as_str()) {
        refuse!("--backend {:?}: expected auto, gpu or cpu", o.backend);
    }
    let name = base_name(study, o)?;
    let data = data_dir(&name);
    let labels = json!({ "app.kubernetes.io/name": "auvmc", "auvmc/study": name });
    let threads = o
        .cpus_per_pod
        .map_or(String::new(), |c| format!(" --threads {c}"));
    if o.merge {
        let mut cmd = format!(
            "exec auvmc merge {}",
            shell_quote(&format!("{data}/merged"))
        );
        for k in 0..o.shards {
            cmd += &format!(" {}", shell_quote(&format!("{data}/shards/shard-{k}")));
        }
        return Ok(vec![json!({
            "apiVersion": "batch/v1",
            "kind": "Job",
            "metadata": { "name": format!("{name}-merge"), "labels": labels },
            "spec": {
                "completions": 1,
                "parallelism": 1,
                "backoffLimit": 2,
                "template": {
                    "metadata": { "labels": labels },
                    "spec": {
                        "restartPolicy": "Never",
                        "containers": [{
                            "name": "merge",
                            "image": o.image,
                            "command": ["/bin/sh", "-c", cmd],
                            "volumeMounts": mounts(),
                        }],
                        "volumes": volumes(&name, o),
                    }
                }
            }
        })]);
    }
    let study_file = format!("{STUDY_MOUNT}/study.toml");
    let script = format!(
        "D={data}/shards/shard-$JOB_COMPLETION_INDEX; \
         if [ -e \"$D/shard.json\" ] || [ -e \"$D/sweep.json\" ]; then \
         exec auvmc run {study_file} --shard auto --resume \"$D\" --backend {b} --quiet{threads}; \
         else exec auvmc run {study_file} --shard auto --out \"$D\" --backend {b} --quiet{threads}; fi",
        b = o.backend
    );
    let config = json!({
        "apiVersion": "v1",
        "kind": "ConfigMap",
        "metadata": { "name": format!("{name}-study"), "labels": labels },
        "data": { "study.toml": study.resolved_toml() },
    });
    let job = json!({
        "apiVersion": "batch/v1",
        "kind": "Job",
        "metadata": { "name": format!("{name}-shards"), "labels": labels },
        "spec": {
            "completionMode": "Indexed",
            "completions": o.shards,
            "parallelism": o.parallelism.unwrap_or(o.shards).min(o.shards),
            // A failed pod is started again (and resumes its shard) up to this many times in all.
            "backoffLimit": o.shards.saturating_mul(2).max(6),
            "template": {
                "metadata": { "labels": labels },
                "spec": {
                    "restartPolicy": "Never",
                    "containers": [{
                        "name": "shard",
                        "image": o.image,
                        "command": ["/bin/sh", "-c", script],
                        "env": [ { "name": "AUVMC_SHARDS", "value": o.shards.to_string() } ],
                        "resources": resources(o),
                        "volumeMounts": mounts(),
                    }],
                    "volumes": volumes(&name, o),
                }
            }
        }
    });
    Ok(vec![config, job])
}

/// The manifests as one YAML stream (documents separated by `---`).
pub fn yaml(docs: &[Value]) -> Result<String> {
    let mut out = String::new();
    for d in docs {
        out += "---\n";
        out += &serde_norway::to_string(d).context("writing YAML")?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::dns_name;

    #[test]
    fn names_are_dns_labels() {
        assert_eq!(dns_name("Paper study_2"), "paper-study-2");
        assert_eq!(dns_name("--x--"), "x");
        assert_eq!(dns_name(&"a".repeat(80)).len(), 40);
    }
}
