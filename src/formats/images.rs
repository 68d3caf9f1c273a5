//! (format module: to be filled)
