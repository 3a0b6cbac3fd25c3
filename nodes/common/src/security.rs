//! DDS Security (authentication, access control, encryption) configured the way SROS2 and
//! rcl configure it, so a keystore made for ROS 2 nodes works for ours:
//! - `ROS_SECURITY_ENABLE=true` turns it on;
//! - `ROS_SECURITY_KEYSTORE` is the keystore, laid out as `ros2 security create_keystore`
//!   makes it: `enclaves/<enclave>/` holds `cert.pem`, `key.pem`, `identity_ca.cert.pem`,
//!   `permissions_ca.cert.pem`, `governance.p7s` and `permissions.p7s`;
//! - the enclave is `ROS_SECURITY_ENCLAVE_OVERRIDE`, else `--ros-args --enclave`, else `/`;
//! - `ROS_SECURITY_STRATEGY=Enforce` refuses to start without those files; `Permissive`
//!   (rcl's default) starts unsecured and says so.

use std::{
    path::{Path, PathBuf},
    sync::OnceLock,
};

/// The files an enclave directory must hold (rmw_dds_common's names).
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

#[derive(Debug, thiserror::Error)]
pub enum SecurityError {
    #[error("ROS_SECURITY_ENABLE=true but ROS_SECURITY_KEYSTORE is not set")]
    NoKeystore,
    #[error(
        "ROS_SECURITY_STRATEGY=Enforce: enclave {enclave:?} in keystore {keystore} lacks {file}"
    )]
    MissingFile {
        enclave: String,
        keystore: PathBuf,
        file: &'static str,
    },
    #[error("enclave {0:?} must be an absolute path of names, like /pernav/sim_stub")]
    BadEnclave(String),
    #[error("ROS_SECURITY_STRATEGY={0:?} is neither Enforce nor Permissive")]
    BadStrategy(String),
    #[error("ROS_SECURITY_ENABLE=true, but this build has no DDS Security (feature `security`)")]
    NotBuilt,
}

static ENCLAVE_ARG: OnceLock<String> = OnceLock::new();

/// Records `--ros-args --enclave` for [`from_env`] (the node set-up calls it once).
pub fn set_enclave_arg(enclave: &str) {
    let _ = ENCLAVE_ARG.set(enclave.to_string());
}

/// The enclave directory to secure this process's participant with, or `None` when
/// security is off (or Permissive and the files are missing, which is logged).
///
/// # Errors
/// Security on with no keystore, a malformed enclave or strategy, missing files under
/// Enforce, or a build without the feature.
pub fn from_env() -> Result<Option<PathBuf>, SecurityError> {
    let var = |name: &str| std::env::var(name).ok();
    resolve(
        &var,
        ENCLAVE_ARG.get().map(String::as_str),
        cfg!(feature = "security"),
    )
}

fn resolve(
    var: &dyn Fn(&str) -> Option<String>,
    enclave_arg: Option<&str>,
    built: bool,
) -> Result<Option<PathBuf>, SecurityError> {
    let var = |name: &str| var(name).filter(|v| !v.trim().is_empty());
    if !var("ROS_SECURITY_ENABLE").is_some_and(|v| v.trim().eq_ignore_ascii_case("true")) {
        return Ok(None);
    }
    if !built {
        return Err(SecurityError::NotBuilt);
    }
    let enforce = match var("ROS_SECURITY_STRATEGY").as_deref().map(str::trim) {
        None | Some("Permissive") => false,
        Some("Enforce") => true,
        Some(other) => return Err(SecurityError::BadStrategy(other.into())),
    };
    let keystore = PathBuf::from(var("ROS_SECURITY_KEYSTORE").ok_or(SecurityError::NoKeystore)?);
    let enclave = var("ROS_SECURITY_ENCLAVE_OVERRIDE")
        .or_else(|| enclave_arg.map(str::to_string))
        .unwrap_or_else(|| "/".into());
    let dir = enclave_dir(&keystore, &enclave)?;
    if let Some(file) = ENCLAVE_FILES.iter().find(|f| !dir.join(f).is_file()) {
        if enforce {
            return Err(SecurityError::MissingFile {
                enclave,
                keystore,
                file,
            });
        }
        tracing::warn!(
            "ROS_SECURITY_STRATEGY=Permissive: enclave {enclave:?} lacks {file}; \
             running WITHOUT DDS Security"
        );
        return Ok(None);
    }
    tracing::info!(
        "DDS Security on: enclave {enclave:?} from {}",
        keystore.display()
    );
    Ok(Some(dir))
}

/// `keystore/enclaves/<enclave>`, refusing `..` and empty or relative enclaves.
fn enclave_dir(keystore: &Path, enclave: &str) -> Result<PathBuf, SecurityError> {
    let bad = || SecurityError::BadEnclave(enclave.into());
    let rest = enclave.strip_prefix('/').ok_or_else(bad)?;
    let mut dir = keystore.join("enclaves");
    for part in rest.split('/').filter(|p| !p.is_empty()) {
        if part == "." || part == ".." {
            return Err(bad());
        }
        dir.push(part);
    }
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |name| {
            pairs
                .iter()
                .find(|(k, _)| *k == name)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn sros2_variables_decide_like_rcl() {
        let ks = std::env::temp_dir().join(format!("pernav-ks-{}", std::process::id()));
        let dir = ks.join("enclaves/pernav/sim_stub");
        std::fs::create_dir_all(&dir).unwrap();
        let ks_str = ks.to_str().unwrap();
        let on = |strategy: &'static str| {
            vec![
                ("ROS_SECURITY_ENABLE", "true"),
                ("ROS_SECURITY_STRATEGY", strategy),
                ("ROS_SECURITY_KEYSTORE", ks_str),
            ]
        };
        assert!(resolve(&env(&[]), None, true).unwrap().is_none());
        assert!(
            resolve(&env(&[("ROS_SECURITY_ENABLE", "false")]), None, true)
                .unwrap()
                .is_none()
        );
        let e = resolve(&env(&on("Enforce")), None, false).unwrap_err();
        assert!(matches!(e, SecurityError::NotBuilt), "{e}");
        // Missing files: Enforce refuses naming the file, Permissive runs unsecured.
        let e = resolve(&env(&on("Enforce")), Some("/pernav/sim_stub"), true).unwrap_err();
        assert!(e.to_string().contains("identity_ca.cert.pem"), "{e}");
        assert!(
            resolve(&env(&on("Permissive")), Some("/pernav/sim_stub"), true)
                .unwrap()
                .is_none()
        );
        for f in ENCLAVE_FILES {
            std::fs::write(dir.join(f), "x").unwrap();
        }
        assert_eq!(
            resolve(&env(&on("Enforce")), Some("/pernav/sim_stub"), true).unwrap(),
            Some(dir.clone())
        );
        // The override wins over --enclave; the root enclave lacks the files.
        let mut vars = on("Enforce");
        vars.push(("ROS_SECURITY_ENCLAVE_OVERRIDE", "/"));
        assert!(resolve(&env(&vars), Some("/pernav/sim_stub"), true).is_err());
        let e = resolve(&env(&on("Strict")), None, true).unwrap_err();
        assert!(matches!(e, SecurityError::BadStrategy(_)), "{e}");
        let e = resolve(&env(&[("ROS_SECURITY_ENABLE", "true")]), None, true).unwrap_err();
        assert!(matches!(e, SecurityError::NoKeystore), "{e}");
        let _ = std::fs::remove_dir_all(&ks);
    }

    #[test]
    fn enclaves_map_into_the_keystore() {
        let k = Path::new("/ks");
        assert_eq!(enclave_dir(k, "/").unwrap(), Path::new("/ks/enclaves"));
        assert_eq!(
            enclave_dir(k, "/pernav/sim_stub").unwrap(),
            Path::new("/ks/enclaves/pernav/sim_stub")
        );
        assert!(enclave_dir(k, "pernav").is_err());
        assert!(enclave_dir(k, "/pernav/../../etc").is_err());
    }
}
