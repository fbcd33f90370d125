// Form fields generated from the service's OpenAPI schema (GET /openapi.json), so the
// console offers exactly the options the API declares (uavchaos/planning/options.py is
// the one declaration; the REST schemas are derived from it): names, units, bounds,
// defaults, enums and docs all come from the schema. Values equal to the default are not
// sent; range checks are the server's (its 422 is shown next to the field).

export function resolve(spec, schema) {
  if (schema?.anyOf) schema = schema.anyOf.find((b) => b.$ref) ?? schema; // "X | null"
  if (schema && schema.$ref) {
    const name = schema.$ref.split("/").pop();
    return spec.components.schemas[name];
  }
  return schema;
}

function nonNull(s) {
  if (s.anyOf) {
    const branch = s.anyOf.find((b) => b.type !== "null");
    return { ...branch, nullable: true };
  }
  return s;
}

function el(tag, attrs = {}, text) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    e.setAttribute(k, v === true ? "" : String(v));
  }
  if (text !== undefined) e.textContent = text;
  return e;
}

export function errorSlot(id) {
  return el("p", { class: "field-error", id: `err-${id}`, role: "alert" });
}

function sameValue(a, b) {
  return JSON.stringify(a) === JSON.stringify(b);
}

/**
 * One fieldset per schema: returns {read() -> {values} | throws FieldError}.
 * opts.primary: fields shown at once (the rest under "More options");
 * opts.choices: {field: [values]} for free strings with known values (select);
 * opts.multi: {field: [values]} for string arrays (checkbox group);
 * opts.required: fields that must be given; opts.omit: fields not shown.
 */
export function renderSection(container, spec, section, schema, opts = {}) {
  schema = resolve(spec, schema);
  const fs = el("fieldset", { id: `fs-${section}` });
  fs.append(el("legend", {}, opts.legend ?? section));
  const more = el("details", { class: "more" });
  more.append(el("summary", {}, `More ${opts.legend ?? section} options`));
  const fields = [];
  const props = schema.properties ?? {};
  for (const [name, raw] of Object.entries(props)) {
    if ((opts.omit ?? []).includes(name)) continue;
    const s = nonNull(raw);
    // a product default (options.py `product=`, e.g. planner.unpredictability) applies only
    // when no other option of the section is given: shown as "(default: ...)", never
    // preselected, and a value picked is always sent
    const product = raw.product_default ?? s.product_default;
    const def = product === undefined ? raw.default : undefined;
    const id = `f-${section}-${name}`;
    const path = `${section}.${name}`;
    const wrap = el("div", { class: "field" });
    const unit = raw.unit ?? s.unit;
    const labelText = unit ? `${name} (${unit})` : name;
    const helpId = `${id}-help`;
    const help = raw.description ?? s.description;
    let input;
    let kind;
    const choices = opts.choices?.[name] ?? s.enum;
    if (opts.multi?.[name]) {
      kind = "multi";
      input = el("fieldset", { id, class: "multi", "aria-describedby": help ? helpId : undefined });
      input.append(el("legend", {}, labelText));
      for (const v of opts.multi[name]) {
        const cid = `${id}-${v}`;
        const cb = el("input", { type: "checkbox", id: cid, value: v });
        if ((def ?? []).includes(v)) cb.checked = true;
        const lab = el("label", { for: cid }, v);
        const row = el("span", { class: "check" });
        row.append(cb, lab);
        input.append(row);
      }
      wrap.append(input);
    } else {
      wrap.append(el("label", { for: id }, labelText));
      if (choices) {
        kind = "select";
        input = el("select", { id, name: path });
        if (product !== undefined) {
          input.append(el("option", { value: "" }, `(default: ${product}, or none with other options)`));
        } else if (s.nullable || def === undefined) {
          input.append(el("option", { value: "" }, def === undefined ? "(none)" : "(default)"));
        }
        for (const v of choices) {
          const o = el("option", { value: JSON.stringify(v) }, String(v));
          if (sameValue(v, def)) o.selected = true;
          input.append(o);
        }
      } else if (s.type === "boolean") {
        kind = "bool";
        input = el("input", { id, name: path, type: "checkbox" });
        input.checked = def === true;
      } else if (s.type === "number" || s.type === "integer") {
        kind = s.type;
        const min = s.minimum ?? s.exclusiveMinimum;
        input = el("input", {
          id,
          name: path,
          type: "number",
          step: s.type === "integer" ? 1 : "any",
          min,
          max: s.maximum,
          placeholder: def === undefined || def === null ? "none" : undefined,
        });
        if (def !== undefined && def !== null) input.value = String(def);
      } else if (s.type === "array") {
        kind = "list";
        input = el("input", { id, name: path, placeholder: "comma separated" });
        if (Array.isArray(def)) input.value = def.join(", ");
      } else if (s.type === "object" || s.additionalProperties !== undefined) {
        kind = "json";
        input = el("textarea", { id, name: path, rows: 2, placeholder: "JSON object, e.g. {}" });
      } else {
        kind = "string";
        input = el("input", { id, name: path, maxlength: s.maxLength, placeholder: def ?? "" });
        if (opts.required?.includes(name) && opts.values?.[name]) input.value = opts.values[name];
      }
      if (help) input.setAttribute("aria-describedby", `${helpId} err-${path}`);
      if (opts.required?.includes(name)) input.setAttribute("aria-required", "true");
      wrap.append(input);
    }
    if (help) wrap.append(el("p", { class: "hint", id: helpId }, help));
    wrap.append(errorSlot(path));
    const primary = (opts.primary ?? Object.keys(props)).includes(name);
    (primary ? fs : more).append(wrap);
    fields.push({ name, kind, input, def, path, itemType: s.items?.type ?? s.prefixItems?.[0]?.type });
  }
  if (more.childElementCount > 1) fs.append(more);
  fs.append(errorSlot(section));
  container.append(fs);

  function read() {
    const out = {};
    const problems = [];
    for (const f of fields) {
      let v;
      const text = f.input.value?.trim?.() ?? "";
      if (f.kind === "multi") {
        v = [...f.input.querySelectorAll("input:checked")].map((c) => c.value);
      } else if (f.kind === "select") {
        if (f.input.value === "") continue;
        v = JSON.parse(f.input.value);
      } else if (f.kind === "bool") {
        v = f.input.checked;
      } else if (f.kind === "number" || f.kind === "integer") {
        if (f.input.validity.badInput) {
          problems.push([f.path, "not a number"]);
          continue;
        }
        if (text === "") continue;
        v = Number(text);
      } else if (f.kind === "list") {
        if (text === "") continue;
        // "4x4" is a list of numbers; a string item (a connection, "tcp://box:5760") may hold an x
        const numeric = f.itemType === "number" || f.itemType === "integer";
        v = text.split(numeric ? /[,x\s]+/ : /[,\s]+/).filter(Boolean);
        if (numeric) v = v.map(Number);
      } else if (f.kind === "json") {
        if (text === "") continue;
        try {
          v = JSON.parse(text);
        } catch (_) {
          problems.push([f.path, "not valid JSON"]);
          continue;
        }
      } else {
        if (text === "") continue;
        v = text;
      }
      if (f.def !== undefined && sameValue(v, f.def)) continue;
      out[f.name] = v;
    }
    return { values: out, problems };
  }
  return { read, fields };
}
