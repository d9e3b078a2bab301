//! What can go wrong in the transport: which operation, on which service, and iceoryx2's
//! reason.

/// A transport failure: which operation, on which service, and iceoryx2's reason.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The prefix cannot be used as an iceoryx2 file name prefix.
    #[error("invalid iceoryx2 prefix {prefix:?}: {reason}")]
    Prefix { prefix: String, reason: String },
    /// The node could not be created.
    #[error("cannot create the iceoryx2 node of {process}: {reason}")]
    Node { process: String, reason: String },
    /// A service could not be opened or created (e.g. its QoS disagrees with the opener's).
    #[error("cannot open service {service}: {reason}")]
    Service { service: String, reason: String },
    /// A port could not be created.
    #[error("cannot create a {port} on {service}: {reason}")]
    Port {
        port: &'static str,
        service: String,
        reason: String,
    },
    /// A sample could not be loaned or sent.
    #[error("cannot publish on {service}: {reason}")]
    Send { service: String, reason: String },
    /// A frame is larger than the frame service was sized for.
    #[error("a frame of {bytes} bytes exceeds the {capacity} bytes the camera/frame publisher was sized for")]
    FrameTooLarge { bytes: usize, capacity: usize },
    /// The wait set failed.
    #[error("waiting failed: {reason}")]
    Wait { reason: String },
}

pub(crate) fn service_err(service: &str, err: impl core::fmt::Debug) -> TransportError {
    TransportError::Service {
        service: service.to_string(),
        reason: format!("{err:?}"),
    }
}

pub(crate) fn port_err(
    port: &'static str,
    service: &str,
    err: impl core::fmt::Debug,
) -> TransportError {
    TransportError::Port {
        port,
        service: service.to_string(),
        reason: format!("{err:?}"),
    }
}

pub(crate) fn send_err(service: &str, err: impl core::fmt::Debug) -> TransportError {
    TransportError::Send {
        service: service.to_string(),
        reason: format!("{err:?}"),
    }
}

pub(crate) fn wait_err(err: impl core::fmt::Debug) -> TransportError {
    TransportError::Wait {
        reason: format!("{err:?}"),
    }
}
