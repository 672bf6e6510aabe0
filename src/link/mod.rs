//! The link: the wire protocol, its codec, the transports (serial, pseudo-terminal,
//! in-process) and the client API through which every host-side part talks to a device.
