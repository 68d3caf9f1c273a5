//! A SuperNode's identity: its P-384 key pair. Every Fleet request carries the public key (PEM,
//! base64), an ISO-8601 UTC timestamp and an ECDSA-SHA256 signature of that timestamp (DER,
//! base64), even on an insecure connection; the SuperLink accepts timestamps from 5 s ahead of
//! its clock to 305 s behind it.

use std::path::Path;

use base64::Engine as _;
use base64::engine::general_purpose::STANDARD as BASE64;
use p384::ecdsa::signature::hazmat::PrehashSigner;
use p384::ecdsa::{DerSignature, SigningKey};
use p384::pkcs8::{DecodePrivateKey, EncodePrivateKey, EncodePublicKey, LineEnding};
use sha2::{Digest, Sha256};

#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    #[error("cannot read the node key {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error(
        "{path} is not a P-384 private key in PEM (OpenSSH `BEGIN OPENSSH PRIVATE KEY`, as `ssh-keygen -t ecdsa -b 384` writes for flwr; PKCS#8 `BEGIN PRIVATE KEY`; or SEC1 `BEGIN EC PRIVATE KEY`): {why}"
    )]
    Parse { path: String, why: String },
    #[error("cannot encode the node key: {0}")]
    Encode(String),
}

/// The node's key pair and the public key as the SuperLink stores it.
#[derive(Clone)]
pub struct NodeKey {
    signing: SigningKey,
    /// SubjectPublicKeyInfo PEM, byte for byte what Python's `cryptography` writes.
    public_pem: Vec<u8>,
}

impl std::fmt::Debug for NodeKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "NodeKey({})", self.fingerprint())
    }
}

impl NodeKey {
    fn from_secret(secret: p384::SecretKey) -> Result<Self, KeyError> {
        let public_pem = (secret.public_key().to_public_key_pem(LineEnding::LF))
            .map_err(|e| KeyError::Encode(e.to_string()))?
            .into_bytes();
        Ok(Self {
            signing: SigningKey::from(secret),
            public_pem,
        })
    }

    /// A key from PEM text: OpenSSH, the format flwr's `--auth-supernode-private-key` reads
    /// (`ssh-keygen -t ecdsa -b 384 -N ""`, unencrypted as flwr requires); PKCS#8, as
    /// `openssl genpkey` and falltool write it; or SEC1, as `openssl ecparam -genkey` does.
    pub fn from_pem(pem: &str, path: &str) -> Result<Self, KeyError> {
        let parse = |why: String| KeyError::Parse {
            path: path.to_string(),
            why,
        };
        let secret = if pem.contains("BEGIN OPENSSH PRIVATE KEY") {
            openssh_secret(pem).map_err(parse)?
        } else if pem.contains("BEGIN EC PRIVATE KEY") {
            p384::SecretKey::from_sec1_pem(pem).map_err(|e| parse(e.to_string()))?
        } else {
            p384::SecretKey::from_pkcs8_pem(pem).map_err(|e| parse(e.to_string()))?
        };
        Self::from_secret(secret)
    }

    pub fn read(path: &Path) -> Result<Self, KeyError> {
        let shown = path.display().to_string();
        let pem = std::fs::read_to_string(path).map_err(|source| KeyError::Read {
            path: shown.clone(),
            source,
        })?;
        Self::from_pem(&pem, &shown)
    }

    /// A fresh key from the operating system's randomness.
    pub fn generate() -> Result<Self, KeyError> {
        use rand::RngCore as _;
        let mut rng = rand::rng();
        loop {
            let mut bytes = [0u8; 48];
            rng.fill_bytes(&mut bytes);
            // Fails only for the zero scalar or one ≥ the group order (about 2^-190).
            if let Ok(secret) = p384::SecretKey::from_slice(&bytes) {
                return Self::from_secret(secret);
            }
        }
    }

    /// The private key as PKCS#8 PEM.
    pub fn private_pem(&self) -> Result<String, KeyError> {
        let secret = p384::SecretKey::from(self.signing.as_nonzero_scalar());
        let pem =
            (secret.to_pkcs8_pem(LineEnding::LF)).map_err(|e| KeyError::Encode(e.to_string()))?;
        Ok(pem.to_string())
    }

    pub fn public_pem(&self) -> &[u8] {
        &self.public_pem
    }

    /// The public key as one OpenSSH line (`ecdsa-sha2-nistp384 AAAA…`): what `flwr supernode
    /// register` takes, for a SuperLink that admits only registered nodes.
    pub fn public_openssh(&self) -> Result<String, KeyError> {
        let public = ssh_key::public::EcdsaPublicKey::from(self.signing.verifying_key());
        (ssh_key::PublicKey::new(public.into(), "falltool fl-client"))
            .to_openssh()
            .map_err(|e| KeyError::Encode(e.to_string()))
    }

    /// The `flwr-public-key` header.
    pub fn public_header(&self) -> String {
        BASE64.encode(&self.public_pem)
    }

    /// The first 16 hex digits of the public key's SHA-256, to name the node in messages.
    pub fn fingerprint(&self) -> String {
        let digest = Sha256::digest(&self.public_pem);
        digest[..8].iter().map(|b| format!("{b:02x}")).collect()
    }

    /// ECDSA over SHA-256 of `message`, DER-encoded and base64'd (`cryptography`'s
    /// `sign(message, ECDSA(SHA256()))`); deterministic (RFC 6979).
    pub fn sign(&self, message: &[u8]) -> String {
        let digest = Sha256::digest(message);
        let signature: p384::ecdsa::Signature = (self.signing.sign_prehash(&digest))
            .expect("a 32-byte prehash is within P-384's accepted digest sizes");
        let der: DerSignature = signature.to_der();
        BASE64.encode(der.as_bytes())
    }
}

/// The P-384 secret of an OpenSSH private key; other algorithms and encrypted keys are refused
/// as flwr refuses them.
fn openssh_secret(pem: &str) -> Result<p384::SecretKey, String> {
    use ssh_key::private::{EcdsaKeypair, KeypairData};
    let key = ssh_key::PrivateKey::from_openssh(pem).map_err(|e| e.to_string())?;
    if key.is_encrypted() {
        return Err(
            "the key is encrypted with a passphrase; flwr and falltool read only \
                    unencrypted keys (ssh-keygen -N \"\")"
                .into(),
        );
    }
    match key.key_data() {
        KeypairData::Ecdsa(EcdsaKeypair::NistP384 { private, .. }) => {
            p384::SecretKey::from_slice(private.as_slice()).map_err(|e| e.to_string())
        }
        _ => Err(format!(
            "it is an OpenSSH {} key; a SuperNode's key is ECDSA on P-384 (ssh-keygen -t ecdsa -b 384)",
            key.algorithm()
        )),
    }
}

/// The timestamp a request signs: `datetime.now(tz=UTC).isoformat()`'s format.
pub fn timestamp(now: chrono::DateTime<chrono::Utc>) -> String {
    now.format("%Y-%m-%dT%H:%M:%S%.6f+00:00").to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use p384::ecdsa::signature::hazmat::PrehashVerifier;

    #[test]
    fn a_key_round_trips_through_pkcs8_and_signs_verifiably() {
        let key = NodeKey::generate().unwrap();
        let again = NodeKey::from_pem(&key.private_pem().unwrap(), "k.pem").unwrap();
        assert_eq!(key.public_pem(), again.public_pem());
        let pem = std::str::from_utf8(key.public_pem()).unwrap();
        assert!(pem.starts_with("-----BEGIN PUBLIC KEY-----\n"), "{pem}");
        assert!(pem.ends_with("-----END PUBLIC KEY-----\n"), "{pem}");
        let sig = BASE64
            .decode(key.sign(b"2026-12-18T12:00:00.000000+00:00"))
            .unwrap();
        let sig = p384::ecdsa::Signature::from_der(&sig).unwrap();
        let verifying = key.signing.verifying_key();
        let digest = Sha256::digest(b"2026-12-18T12:00:00.000000+00:00");
        verifying.verify_prehash(&digest, &sig).unwrap();
        assert!(
            verifying
                .verify_prehash(&Sha256::digest(b"other"), &sig)
                .is_err()
        );
    }

    #[test]
    fn a_non_key_is_refused_naming_the_file() {
        let err = NodeKey::from_pem("hello", "node.pem")
            .unwrap_err()
            .to_string();
        assert!(err.contains("node.pem is not a P-384 private key"), "{err}");
    }

    /// The fixture's key pair was made by `ssh-keygen -t ecdsa -b 384 -N ""` (a test key, never
    /// used anywhere); its PKCS#8 form by `ssh-keygen -p -m PKCS8` from the same file.
    #[test]
    fn an_openssh_key_is_the_same_key_as_its_pkcs8_form_and_prints_its_public_line() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/cli-tests/fixtures/node-keys");
        let read = |name: &str| std::fs::read_to_string(format!("{dir}/{name}")).unwrap();
        let openssh = NodeKey::from_pem(&read("openssh_p384"), "openssh_p384").unwrap();
        let pkcs8 = NodeKey::from_pem(&read("pkcs8_p384.pem"), "pkcs8_p384.pem").unwrap();
        assert_eq!(openssh.public_pem(), pkcs8.public_pem());
        let line = openssh.public_openssh().unwrap();
        let theirs = read("openssh_p384.pub");
        let field = |s: &str, i: usize| s.split_whitespace().nth(i).unwrap().to_string();
        assert_eq!(field(&line, 0), "ecdsa-sha2-nistp384");
        assert_eq!(field(&line, 1), field(&theirs, 1));
        for (name, why) in [
            ("openssh_ed25519", "OpenSSH ssh-ed25519 key"),
            ("openssh_p384_encrypted", "encrypted with a passphrase"),
        ] {
            let err = NodeKey::from_pem(&read(name), name)
                .unwrap_err()
                .to_string();
            assert!(err.contains(name) && err.contains(why), "{err}");
        }
    }

    #[test]
    fn the_timestamp_has_pythons_isoformat() {
        let t = chrono::DateTime::from_timestamp(1766059200, 125_000_000).unwrap();
        assert_eq!(timestamp(t), "2025-12-18T12:00:00.125000+00:00");
    }

    #[test]
    fn a_flwr_key_gives_the_public_pem_flwr_writes() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/cli-tests/fixtures/flower_objects.json"
        );
        let g: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let key = NodeKey::from_pem(g["node_key"]["private_pem"].as_str().unwrap(), "k").unwrap();
        assert_eq!(
            key.public_pem(),
            g["node_key"]["public_pem"].as_str().unwrap().as_bytes()
        );
        assert_eq!(
            key.private_pem().unwrap(),
            g["node_key"]["private_pem"].as_str().unwrap()
        );
    }
}
