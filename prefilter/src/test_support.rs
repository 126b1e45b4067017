//! What the crate's own tests return and check with.

/// Any error, with `?` on strings and library errors alike.
pub(crate) type TestResult<T = ()> = core::result::Result<T, Box<dyn std::error::Error>>;

/// `anyhow::ensure!` for the crate's tests: return an error with the message unless `cond`.
macro_rules! ensure {
    ($cond:expr $(,)?) => {{
        let holds: bool = $cond;
        if !holds {
            return Err(format!("check failed: {}", stringify!($cond)).into());
        }
    }};
    ($cond:expr, $($msg:tt)+) => {{
        let holds: bool = $cond;
        if !holds {
            return Err(format!($($msg)+).into());
        }
    }};
}
pub(crate) use ensure;
