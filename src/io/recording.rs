//! Binary recordings (bincode 2.0.1): added with the streaming service.
