//! A recursive-descent parser of scalar expressions into a [`Graph`].
//!
//! ```text
//! expr    := term (('+' | '−') term)*
//! term    := unary (('*' | '/') unary)*
//! unary   := ('−' | '+') unary | power
//! power   := primary (('^' | '**') unary)?          (right associative: a^b^c = a^(b^c))
//! primary := number | name | name '(' expr ')' | '(' expr ')'
//! ```
//!
//! `-x^2` is `-(x^2)`; `2^-1` is `0.5`. Names are symbols (states, parameters), the constant
//! `pi`, or functions ([`Func::NAMES`]). Constants are folded while parsing, so an expression of
//! parameters only is a number, and `log(-1)` is an error at its position.
//!
//! The recursion is bounded: every `(`, function call, sign and exponent opens one level, and
//! more than [`Limits::depth`] levels is an error at the position of the level that exceeds it
//! (each level costs at most five stack frames of this parser, so the default 256 levels fit
//! easily in the 2 MiB stack of a test thread). A number is a whole token: `2.0.0`, `1e5e3`
//! or `2x` is an error naming it, as is a literal that is not finite (`1e999`).

use std::collections::HashMap;

use crate::graph::{FoldError, FoldKind, Func, Graph, Id, Limit, Limits, Span};

/// What a name stands for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Symbol {
    /// State `x_i`.
    State(u32),
    /// A number (a parameter).
    Value(f64),
}

/// A parse failure: the reason and the character range.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum ParseFailure {
    Syntax { reason: String, span: Span },
    Unknown { name: String, span: Span },
    Fold(FoldError),
    Limit { limit: Limit, span: Span },
}

impl From<FoldError> for ParseFailure {
    fn from(e: FoldError) -> Self {
        match e.kind {
            FoldKind::Limit(limit) => ParseFailure::Limit {
                limit,
                span: e.span,
            },
            FoldKind::Domain(_) => ParseFailure::Fold(e),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64),
    Name(String),
    Op(char),
    Pow,
    LParen,
    RParen,
    End,
}

fn lex(text: &str) -> Result<Vec<(Tok, Span)>, ParseFailure> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0usize;
    let span = |a: usize, b: usize| Span {
        start: a as u32,
        end: b as u32,
    };
    while i < chars.len() {
        let c = chars[i];
        let start = i;
        if c.is_whitespace() {
            i += 1;
            continue;
        }
        if c.is_ascii_digit() || (c == '.' && chars.get(i + 1).is_some_and(|d| d.is_ascii_digit()))
        {
            i = number_end(&chars, i);
            let v = number(&chars, start, i)?;
            out.push((Tok::Num(v), span(start, i)));
            continue;
        }
        if c.is_alphabetic() || c == '_' {
            while i < chars.len() && (chars[i].is_alphanumeric() || chars[i] == '_') {
                i += 1;
            }
            out.push((Tok::Name(chars[start..i].iter().collect()), span(start, i)));
            continue;
        }
        let tok = match c {
            '*' if chars.get(i + 1) == Some(&'*') => {
                i += 1;
                Tok::Pow
            }
            '^' => Tok::Pow,
            '+' | '*' | '/' => Tok::Op(c),
            '-' | '−' => Tok::Op('-'),
            '×' | '·' => Tok::Op('*'),
            '÷' => Tok::Op('/'),
            '(' => Tok::LParen,
            ')' => Tok::RParen,
            _ => {
                return Err(ParseFailure::Syntax {
                    reason: format!("unexpected character `{c}`"),
                    span: span(start, start + 1),
                })
            }
        };
        i += 1;
        out.push((tok, span(start, i)));
    }
    out.push((Tok::End, span(chars.len(), chars.len())));
    Ok(out)
}

/// The value of the number `chars[start..end]` (see [`number_end`]): an error when it runs on
/// into more digits, points or letters (`2.0.0`, `1e5e3`, `2x`) or is not finite (`1e999`).
fn number(chars: &[char], start: usize, end: usize) -> Result<f64, ParseFailure> {
    let glued = |c: &char| c.is_alphanumeric() || *c == '.' || *c == '_';
    let tail = chars[end..].iter().take_while(|c| glued(c)).count();
    let span = |b: usize| Span {
        start: start as u32,
        end: b as u32,
    };
    let s: String = chars[start..end].iter().collect();
    if tail > 0 {
        let whole: String = chars[start..end + tail].iter().collect();
        let next = chars[end];
        let numeric = whole
            .chars()
            .all(|c| c.is_ascii_digit() || ".eE".contains(c));
        let reason = if !numeric && (next.is_alphabetic() || next == '_') {
            let name: String = chars[end..end + tail].iter().collect();
            format!(
                "malformed number `{whole}`: a number followed by `{name}` (write `{s}*{name}` \
                 for a product)"
            )
        } else {
            format!(
                "malformed number `{whole}` (a number has one decimal point and one exponent, \
                 e.g. `2.5e-3`)"
            )
        };
        return Err(ParseFailure::Syntax {
            reason,
            span: span(end + tail),
        });
    }
    let v: f64 = s.parse().map_err(|_| ParseFailure::Syntax {
        reason: format!("malformed number `{s}`"),
        span: span(end),
    })?;
    if !v.is_finite() {
        return Err(ParseFailure::Syntax {
            reason: format!("the number `{s}` is not finite (beyond ±1.8e308)"),
            span: span(end),
        });
    }
    Ok(v)
}

/// End of the number starting at `i`: digits, an optional fraction, an optional exponent.
fn number_end(chars: &[char], mut i: usize) -> usize {
    let digits = |i: &mut usize| {
        while *i < chars.len() && chars[*i].is_ascii_digit() {
            *i += 1;
        }
    };
    digits(&mut i);
    if i < chars.len() && chars[i] == '.' {
        i += 1;
        digits(&mut i);
    }
    if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
        let mut j = i + 1;
        if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
            j += 1;
        }
        if j < chars.len() && chars[j].is_ascii_digit() {
            i = j;
            digits(&mut i);
        }
    }
    i
}

struct Parser<'a> {
    toks: Vec<(Tok, Span)>,
    pos: usize,
    graph: &'a mut Graph,
    symbols: &'a HashMap<String, Symbol>,
    /// Levels open (see [`Limits::depth`]).
    depth: usize,
    max_depth: usize,
}

/// Parses `text` into `graph`, resolving names with `symbols`; returns the root node. The
/// graph's [`Limits`] bound the length, the nesting and the number of nodes.
pub(crate) fn parse_into(
    text: &str,
    graph: &mut Graph,
    symbols: &HashMap<String, Symbol>,
) -> Result<Id, ParseFailure> {
    let limits: Limits = graph.limits();
    if let Some((at, _)) = text.char_indices().nth(limits.chars) {
        let at = text[..at].chars().count() as u32;
        return Err(ParseFailure::Limit {
            limit: Limit::Chars(limits.chars),
            span: Span {
                start: at,
                end: at + 1,
            },
        });
    }
    let toks = lex(text)?;
    let mut p = Parser {
        toks,
        pos: 0,
        graph,
        symbols,
        depth: 0,
        max_depth: limits.depth,
    };
    if matches!(p.peek(), Tok::End) {
        return Err(ParseFailure::Syntax {
            reason: "empty expression".into(),
            span: p.span(),
        });
    }
    let root = p.expr()?;
    match p.peek() {
        Tok::End => Ok(root),
        Tok::RParen => Err(p.syntax("unbalanced `)`")),
        _ => Err(p.syntax("expected an operator or the end of the expression")),
    }
}

impl Parser<'_> {
    /// Opens one level of nesting at the current token (an error beyond the limit).
    fn enter(&mut self) -> Result<(), ParseFailure> {
        if self.depth >= self.max_depth {
            return Err(ParseFailure::Limit {
                limit: Limit::Depth(self.max_depth),
                span: self.span(),
            });
        }
        self.depth += 1;
        Ok(())
    }

    /// `f()` inside one more level of nesting (opened at the current token).
    fn nested(
        &mut self,
        f: impl FnOnce(&mut Self) -> Result<Id, ParseFailure>,
    ) -> Result<Id, ParseFailure> {
        self.enter()?;
        let r = f(self);
        self.depth -= 1;
        r
    }

    fn peek(&self) -> &Tok {
        &self.toks[self.pos].0
    }

    fn span(&self) -> Span {
        self.toks[self.pos].1
    }

    fn syntax(&self, reason: &str) -> ParseFailure {
        ParseFailure::Syntax {
            reason: reason.into(),
            span: self.span(),
        }
    }

    fn expr(&mut self) -> Result<Id, ParseFailure> {
        let mut lhs = self.term()?;
        while let Tok::Op(c @ ('+' | '-')) = *self.peek() {
            let sp = self.span();
            self.pos += 1;
            let rhs = self.term()?;
            lhs = if c == '+' {
                self.graph.add(lhs, rhs, sp)?
            } else {
                self.graph.sub(lhs, rhs, sp)?
            };
        }
        Ok(lhs)
    }

    fn term(&mut self) -> Result<Id, ParseFailure> {
        let mut lhs = self.unary()?;
        while let Tok::Op(c @ ('*' | '/')) = *self.peek() {
            let sp = self.span();
            self.pos += 1;
            let rhs = self.unary()?;
            lhs = if c == '*' {
                self.graph.mul(lhs, rhs, sp)?
            } else {
                self.graph.div(lhs, rhs, sp)?
            };
        }
        Ok(lhs)
    }

    fn unary(&mut self) -> Result<Id, ParseFailure> {
        match *self.peek() {
            Tok::Op('-') => {
                let sp = self.span();
                let a = self.nested(|p| {
                    p.pos += 1;
                    p.unary()
                })?;
                Ok(self.graph.neg(a, sp)?)
            }
            Tok::Op('+') => self.nested(|p| {
                p.pos += 1;
                p.unary()
            }),
            _ => self.power(),
        }
    }

    fn power(&mut self) -> Result<Id, ParseFailure> {
        let base = self.primary()?;
        if matches!(self.peek(), Tok::Pow) {
            let sp = self.span();
            let e = self.nested(|p| {
                p.pos += 1;
                p.unary()
            })?;
            return Ok(self.graph.pow(base, e, sp)?);
        }
        Ok(base)
    }

    fn primary(&mut self) -> Result<Id, ParseFailure> {
        let sp = self.span();
        match self.peek().clone() {
            Tok::Num(v) => {
                self.pos += 1;
                Ok(self.graph.konst(v, sp)?)
            }
            Tok::LParen => self.nested(|p| {
                p.pos += 1;
                let e = p.expr()?;
                p.close_paren(sp)?;
                Ok(e)
            }),
            Tok::Name(name) => {
                self.pos += 1;
                self.name(name, sp)
            }
            Tok::End => Err(self.syntax("the expression ends where an operand is expected")),
            _ => Err(self.syntax("expected a number, a name or `(`")),
        }
    }

    fn close_paren(&mut self, open: Span) -> Result<(), ParseFailure> {
        if matches!(self.peek(), Tok::RParen) {
            self.pos += 1;
            Ok(())
        } else {
            Err(ParseFailure::Syntax {
                reason: "this `(` is not closed".into(),
                span: open,
            })
        }
    }

    fn name(&mut self, name: String, sp: Span) -> Result<Id, ParseFailure> {
        if matches!(self.peek(), Tok::LParen) {
            let Some(f) = Func::by_name(&name) else {
                let reason = if self.symbols.contains_key(&name) || name == "pi" {
                    format!("`{name}` is not a function: write `{name}*(…)` for a product")
                } else {
                    format!("unknown function `{name}` (known: {})", Func::NAMES)
                };
                return Err(ParseFailure::Syntax { reason, span: sp });
            };
            let open = self.span();
            let a = self.nested(|p| {
                p.pos += 1;
                let a = p.expr()?;
                p.close_paren(open)?;
                Ok(a)
            })?;
            let call_span = Span {
                start: sp.start,
                end: self.toks[self.pos - 1].1.end,
            };
            return Ok(self.graph.call(f, a, call_span)?);
        }
        match self.symbols.get(&name) {
            Some(Symbol::State(i)) => Ok(self.graph.var(*i, sp)?),
            Some(Symbol::Value(v)) => Ok(self.graph.konst(*v, sp)?),
            None if name == "pi" => Ok(self.graph.konst(std::f64::consts::PI, sp)?),
            None if Func::by_name(&name).is_some() => Err(ParseFailure::Syntax {
                reason: format!("`{name}` is a function: write `{name}(…)`"),
                span: sp,
            }),
            None => Err(ParseFailure::Unknown { name, span: sp }),
        }
    }
}

/// The names in `text` with their spans, in order (empty when `text` does not lex).
pub(crate) fn names(text: &str) -> Vec<(String, Span)> {
    lex(text)
        .map(|toks| {
            toks.into_iter()
                .filter_map(|(t, sp)| match t {
                    Tok::Name(n) => Some((n, sp)),
                    _ => None,
                })
                .collect()
        })
        .unwrap_or_default()
}
