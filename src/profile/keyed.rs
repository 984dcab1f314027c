//! A serde deserializer over a parsed TOML table whose errors name the dotted key they are about
//! and, for an unknown enum value, list the accepted values: the derives of the profile types
//! stay one line per switch, and the messages keep naming the key and the accepted range.

use serde::de::{self, DeserializeSeed, IntoDeserializer, MapAccess, Visitor};
use std::fmt;

/// An error at `key` (dotted, e.g. `switches.projection`; None at the top level).
#[derive(Debug, Clone, PartialEq)]
pub struct KeyedError {
    pub key: Option<String>,
    pub problem: String,
}

impl fmt::Display for KeyedError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.key {
            Some(k) => write!(f, "key `{k}`: {}", self.problem),
            None => f.write_str(&self.problem),
        }
    }
}

impl std::error::Error for KeyedError {}

impl de::Error for KeyedError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        KeyedError {
            key: None,
            problem: msg.to_string(),
        }
    }

    fn unknown_variant(variant: &str, expected: &'static [&'static str]) -> Self {
        let accepted: Vec<String> = expected.iter().map(|n| format!("\"{n}\"")).collect();
        Self::custom(format!(
            "unknown value \"{variant}\"; accepted: {}",
            accepted.join(", ")
        ))
    }
}

/// Deserializes `T` from a TOML table.
pub fn from_table<T: de::DeserializeOwned>(table: &toml::Table) -> Result<T, KeyedError> {
    T::deserialize(Table(table))
}

struct Table<'a>(&'a toml::Table);
struct Value<'a>(&'a toml::Value);

struct Entries<'a> {
    iter: toml::map::Iter<'a>,
    current: Option<(&'a String, &'a toml::Value)>,
}

impl<'de, 'a> MapAccess<'de> for Entries<'a> {
    type Error = KeyedError;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, KeyedError> {
        self.current = self.iter.next();
        match self.current {
            Some((k, _)) => seed
                .deserialize(k.as_str().into_deserializer())
                .map(Some)
                .map_err(|e: KeyedError| KeyedError {
                    key: Some(k.clone()),
                    ..e
                }),
            None => Ok(None),
        }
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, KeyedError> {
        let (key, value) = self
            .current
            .ok_or_else(|| de::Error::custom("a value without its key"))?;
        seed.deserialize(Value(value)).map_err(|mut e| {
            e.key = Some(match e.key.take() {
                Some(inner) => format!("{key}.{inner}"),
                None => key.clone(),
            });
            e
        })
    }
}

impl<'de, 'a> de::Deserializer<'de> for Table<'a> {
    type Error = KeyedError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, KeyedError> {
        visitor.visit_map(Entries {
            iter: self.0.iter(),
            current: None,
        })
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option unit
        unit_struct newtype_struct seq tuple tuple_struct map struct enum identifier ignored_any
    }
}

impl<'de, 'a> de::Deserializer<'de> for Value<'a> {
    type Error = KeyedError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, KeyedError> {
        match self.0 {
            toml::Value::String(s) => visitor.visit_str(s),
            toml::Value::Integer(i) => visitor.visit_i64(*i),
            toml::Value::Float(x) => visitor.visit_f64(*x),
            toml::Value::Boolean(b) => visitor.visit_bool(*b),
            toml::Value::Table(t) => Table(t).deserialize_any(visitor),
            other => Err(de::Error::custom(format!(
                "unsupported value {other} (expected a string, number, boolean or table)"
            ))),
        }
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, KeyedError> {
        match self.0 {
            toml::Value::String(s) => visitor.visit_enum(s.as_str().into_deserializer()),
            other => Err(de::Error::custom(format!("expected a string, got {other}"))),
        }
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf option unit
        unit_struct newtype_struct seq tuple tuple_struct map struct identifier ignored_any
    }
}
