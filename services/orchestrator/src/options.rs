//! A job's options at the gRPC door: the proto message converts into
//! [`pipeline::JobOptions`] (defaults for what it leaves out) here and nowhere else.

pub use pipeline::job::{JobOptions, MAX_GENERATIONS, MAX_POPULATION};

/// The options of a gRPC submission, defaults for what it leaves out; an unknown method
/// is refused by field.
pub fn from_rpc(o: Option<&rpc::v1::JobOptions>) -> Result<JobOptions, rpc::RpcError> {
    let d = JobOptions::default();
    let Some(o) = o else { return Ok(d) };
    let method = match o.method.as_deref() {
        None => d.method,
        Some(m) => {
            pipeline::Method::parse(m).map_err(|e| rpc::RpcError::invalid("options.method", e))?
        }
    };
    Ok(JobOptions {
        seed: o.seed.unwrap_or(d.seed),
        generations: o.generations.unwrap_or(d.generations),
        population: o.population.unwrap_or(d.population),
        coarse: o.coarse.unwrap_or(d.coarse),
        freeze_tool: o.freeze_tool.unwrap_or(d.freeze_tool),
        render: o.render.unwrap_or(d.render),
        method,
        sigma0: o.sigma0.unwrap_or(d.sigma0),
    })
}

/// The proto message of these options, every field set.
pub fn to_rpc(o: &JobOptions) -> rpc::v1::JobOptions {
    rpc::v1::JobOptions {
        seed: Some(o.seed),
        generations: Some(o.generations),
        population: Some(o.population),
        coarse: Some(o.coarse),
        freeze_tool: Some(o.freeze_tool),
        render: Some(o.render),
        method: Some(o.method.name().to_string()),
        sigma0: Some(o.sigma0),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn options_go_through_the_proto_message_unchanged_and_gaps_take_the_defaults() {
        let o = JobOptions {
            seed: 9,
            generations: 3,
            population: 4,
            coarse: 1.5,
            freeze_tool: false,
            render: false,
            method: pipeline::Method::NoTool,
            sigma0: 0.25,
        };
        assert_eq!(from_rpc(Some(&to_rpc(&o))).unwrap(), o);
        assert_eq!(from_rpc(None).unwrap(), JobOptions::default());
        let partial = rpc::v1::JobOptions { population: Some(8), ..Default::default() };
        let read = from_rpc(Some(&partial)).unwrap();
        assert_eq!(read, JobOptions { population: 8, ..JobOptions::default() });
        let unknown = rpc::v1::JobOptions { method: Some("best".into()), ..Default::default() };
        let e = from_rpc(Some(&unknown)).unwrap_err();
        assert!(e.message.starts_with("options.method: unknown method 'best'"), "{e}");
    }
}
